"""Detection of a numerical blow-up of the plant, so that it stops instead of publishing garbage.

After every step: a non-finite state, or an energy balance E(t) − E(0) − ΣW exceeding
``atol + rtol·(|E(t) − E(0)| + Σ|W|)``, W = τ·(θ(t+h) − θ(t)) the exact work of the held torque
(energy created: a step too long for the stiffest mode, or a wrong term); docs/robustness.md,
"Plant blow-up". The energy is evaluated every ``energy_every`` steps; on the compiled path the
kernel computes finiteness, work and energy and hands them to `BlowupMonitor.record`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexbeam_msgs_py.errors import FlexbeamError

FloatArray = NDArray[np.float64]


def energy_balance(energy: float, e0: float, work: float, abs_work: float, rtol: float,
                   atol: float) -> tuple[float, float, float]:
    """ΔE, the excess ΔE − W and its bound atol + rtol (|ΔE| + Σ|W|) [J]: the test's one home."""
    change = energy - e0
    return change, change - work, atol + rtol * (abs(change) + abs_work)


class PlantBlowupError(FlexbeamError, RuntimeError):
    """The plant's state is no longer a valid simulation: non-finite or gaining energy."""


class BlowupMonitor:
    """Watches the plant state step by step and raises `PlantBlowupError` on a blow-up.

    ``energy`` E(x) [J] of x = [θ, q, θ̇, q̇] (θ the first ``n_joints``); ``rtol`` relative to the
    energy exchanged, ``atol`` [J]; the energy is checked every ``energy_every`` steps.
    """

    def __init__(
        self,
        energy: Callable[[FloatArray], float],
        *,
        n_joints: int = 3,
        rtol: float = 0.05,
        atol: float = 1e-3,
        energy_every: int = 10,
    ) -> None:
        self._energy = energy
        self._n = n_joints
        self._rtol = rtol
        self._atol = atol
        self._every = energy_every
        self._steps = 0
        self._e0: float | None = None
        self._work = 0.0
        self._abs_work = 0.0
        self._theta: FloatArray | None = None

    @property
    def energy_function(self) -> Callable[[FloatArray], float]:
        """The energy E(x) [J] the balance uses."""
        return self._energy

    @property
    def work(self) -> float:
        """Work done by the joint torques so far, Σ τ·Δθ [J]."""
        return self._work

    def start(self, t: float, state: ArrayLike) -> None:
        """Record the initial state at time t [s] (E(0) and θ(0))."""
        x = self._finite(t, state)
        self._e0 = float(self._energy(x))
        self._theta = x[: self._n].copy()
        self._work = 0.0
        self._abs_work = 0.0
        self._steps = 0

    def check(self, t: float, state: ArrayLike, tau: ArrayLike) -> None:
        """Check the state at t [s] after a step with τ [N m] held (it tracks θ for the work)."""
        x = self._finite(t, state)
        if self._e0 is None or self._theta is None:
            self.start(t, x)
            return
        theta = x[: self._n]
        # Overflow is a symptom here, not an error: an infinite energy is reported below.
        with np.errstate(over='ignore', invalid='ignore'):
            step_work = float(np.dot(np.asarray(tau, dtype=np.float64), theta - self._theta))
        self._theta = theta.copy()
        self.record(t, x, step_work)

    def record(self, t: float, state: FloatArray, step_work: float,
               energy: float | None = None) -> None:
        """Book one step whose finite state x(t) the caller checked, with its work τ·Δθ [J].

        The compiled period's path; without ``energy`` [J] the monitor computes E(x) when due. Use
        either `check` or this method for one run. PlantBlowupError as `check`.
        """
        self._work += step_work
        self._abs_work += abs(step_work)
        self._steps += 1
        if self._steps % self._every:
            return
        if energy is None:
            with np.errstate(over='ignore', invalid='ignore'):
                energy = float(self._energy(state))
        self._balance(t, energy)

    def _balance(self, t: float, energy: float) -> None:
        if self._e0 is None:
            msg = 'BlowupMonitor.start was not called'
            raise RuntimeError(msg)
        change, excess, bound = energy_balance(energy, self._e0, self._work, self._abs_work,
                                               self._rtol, self._atol)
        if not (np.isfinite(energy) and excess <= bound):
            msg = (
                f'plant blew up at t = {t:.6f} s: energy grew by {change:.6g} J while the joint '
                f'torques did {self._work:.6g} J of work (excess {excess:.6g} J > bound '
                f'{bound:.6g} J); the integration step is too long for the stiffest beam mode '
                '(lower beam.modes or raise sim.rate_hz) or the model is wrong'
            )
            raise PlantBlowupError(msg)

    @staticmethod
    def _finite(t: float, state: ArrayLike) -> FloatArray:
        # Raises, naming the entries, when the state is not finite.
        x = np.asarray(state, dtype=np.float64)
        if np.isfinite(x).all():
            return x
        bad = np.flatnonzero(~np.isfinite(x))
        msg = (
            f'plant blew up at t = {t:.6f} s: state entries {bad[:8].tolist()} are not '
            f'finite ({x[bad[:8]].tolist()}); stopping instead of publishing them'
        )
        raise PlantBlowupError(msg)

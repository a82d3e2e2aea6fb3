"""The simulated plant: the arm + beam model advanced one publish period at a time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexbeam_sim.blowup import BlowupMonitor
from flexbeam_sim.integrators import DEFAULT_MAX_SUBSTEPS, FixedStepIntegrator
from flexbeam_sim.model import ArmBeamModel, ModelParams

FloatArray = NDArray[np.float64]

PAPER_INITIAL_POSITIONS = (2.2, 1.7, 0.2)
_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class PlantTruth:
    """The true beam at t [s]: u, ∂u/∂t at r_k, tip [m], EI u''(t,0), EI u'''(t,0), energy [J]."""

    t: float
    u: FloatArray
    u_dot: FloatArray
    tip: float
    root_moment: float
    root_shear: float
    energy: float


def _vector(name: str, value: ArrayLike, size: int = 3) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.size != size or not np.all(np.isfinite(arr)):
        msg = f'{name}: expected {size} finite numbers, got {value!r}'
        raise ValueError(msg)
    return arr


class Plant:
    """Arm + flexible beam plant stepped at a fixed rate with the joint torque held (ZOH).

    ``rate_hz`` 1/dt [Hz]; θ(0) = ``theta0`` [rad], θ̇(0) = ``dtheta0`` [rad/s], u(0, l) = ``tip0``
    [m] in the first mode's shape; ``blowup`` is checked after every step; at most
    ``max_substeps`` RK4 sub-steps per period (SubstepLimitError); ``kernels`` is
    ``sim.kernels`` (the compiled or the numpy period, `FixedStepIntegrator`). ``t`` [s],
    ``state``, ``tau`` (the torque held over the last step [N m]).
    """

    def __init__(
        self,
        model: ArmBeamModel,
        rate_hz: float = 1000.0,
        theta0: ArrayLike = PAPER_INITIAL_POSITIONS,
        dtheta0: ArrayLike = (0.0, 0.0, 0.0),
        tip0: float = 0.0,
        blowup: BlowupMonitor | None = None,
        max_substeps: int = DEFAULT_MAX_SUBSTEPS,
        kernels: str = 'auto',
    ) -> None:
        if not rate_hz > 0.0:
            msg = f'sim.rate_hz must be > 0, got {rate_hz}'
            raise ValueError(msg)
        self.model = model
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.integrator = FixedStepIntegrator(model, self.dt, max_substeps=max_substeps,
                                              kernels=kernels)
        q0 = np.zeros(model.n_modes)
        q0[0] = float(tip0) / float(model.modes.shape(1.0)[0, 0])
        self.state = model.state(_vector('sim.initial_positions', theta0), q0,
                                 _vector('sim.initial_velocities', dtheta0))
        self._steps = 0
        self.t = 0.0
        self.tau = np.zeros(3)
        self.blowup = BlowupMonitor(model.energy) if blowup is None else blowup
        self.blowup.start(self.t, self._x)
        # [status, work, energy] of the last period, written by the integrator (no allocation).
        self._info = np.zeros(3)
        # The compiled period computes E(x) too; the monitor may take it if it uses this
        # model's energy (a caller's monitor with another energy function computes its own).
        self._kernel_energy = (self.integrator.kernel is not None
                               and self.blowup.energy_function == model.energy)
        # truth() is called every period with the same abscissae: Φ(r_k) and the tip row
        # φ_j(1) are evaluated once, not per call (docs/performance.md).
        self._shape_key: bytes | None = None
        self._shape = np.zeros((0, model.n_modes))
        self._tip_row = model.modes.shape(1.0)[0]

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any],
                        model: ArmBeamModel | None = None) -> Plant:
        """Build the plant at t = 0 from the ``sim.*`` and model parameters (or ``model``)."""
        if model is None:
            model = ArmBeamModel(ModelParams.from_parameters(params))
        monitor = BlowupMonitor(model.energy, rtol=float(params['sim.blowup_energy_rtol']),
                                atol=float(params['sim.blowup_energy_atol']))
        return cls(model, rate_hz=float(params['sim.rate_hz']),
                   theta0=params['sim.initial_positions'],
                   dtheta0=params['sim.initial_velocities'],
                   tip0=float(params['sim.initial_tip_deflection']), blowup=monitor,
                   max_substeps=int(params['sim.max_substeps']),
                   kernels=str(params['sim.kernels']))

    @property
    def state(self) -> FloatArray:
        """The state x = [θ, q, θ̇, q̇], updated in place by `step` (copy it to keep one)."""
        return self._x

    @state.setter
    def state(self, value: ArrayLike) -> None:
        x = np.array(value, dtype=np.float64)
        if x.shape != (self.model.n_state,):
            msg = f'state: expected shape ({self.model.n_state},), got {x.shape}'
            raise ValueError(msg)
        # A C-contiguous float64 copy: the compiled period writes into it unchecked.
        self._x = x

    def step(self, tau: ArrayLike) -> None:
        """Advance one period 1/rate_hz with τ [N m] held.

        One compiled call (`FixedStepIntegrator.advance`: sub-steps, checks, work, energy) when
        numba is installed; a float64 (3,) τ is held as given. ValueError if τ is not three
        finite numbers, PlantBlowupError if the state blew up (`BlowupMonitor`).
        """
        if not (type(tau) is np.ndarray and tau.dtype is _FLOAT64 and tau.shape == (3,)):
            tau = _vector('tau', tau)
        info = self._info
        self.integrator.advance(self._x, tau, info)
        status, work, energy = info.tolist()
        if status < 0.0:
            _vector('tau', tau)  # raises, naming the torque
        self.tau = tau
        self._steps += 1
        # t from the step count, not by summing dt, so stamps stay exact multiples of dt.
        self.t = self._steps * self.dt
        if status == 0.0:
            self.blowup.check(self.t, self._x, tau)  # raises, naming the non-finite entries
        self.blowup.record(self.t, self._x, work, energy if self._kernel_energy else None)

    def tip_deflection(self) -> float:
        """Return u(t, l) = Σ φ_j(1) q_j [m] of the current state (φ_j(1) cached)."""
        # ndarray.dot: half the call overhead of @ for this 1-D product (same ddot).
        return float(self._tip_row.dot(self._x[3:self.model.n_dof]))

    def root_loads(self) -> tuple[float, float]:
        """EI u''(t, 0) [N m] and EI u'''(t, 0) [N] now, by force summation (compiled if it is)."""
        kernel = self.integrator.kernel
        if kernel is not None:
            return kernel.root_loads(self._x, self.tau)
        m, x = self.model, self._x
        n = m.n_dof
        ddth, ddq = m.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], self.tau)
        return m.root_loads(x, ddth, ddq)

    def measurement(self) -> tuple[float, FloatArray, FloatArray]:
        """Return (t [s], θ [rad], θ̇ [rad/s]) of the current state (copies)."""
        n = self.model.n_dof
        return self.t, self.state[:3].copy(), self.state[n:n + 3].copy()

    def truth(self, sample_points: Sequence[float] | FloatArray) -> PlantTruth:
        """Return the true beam field at the abscissae r_k [m], and the root loads, now."""
        m = self.model
        n = m.n_dof
        x = self.state
        r = np.asarray(sample_points, dtype=np.float64)
        key = r.tobytes()
        if key != self._shape_key:
            self._shape_key, self._shape = key, m.shape_matrix(r)
        shape = self._shape
        ddth, ddq = m.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], self.tau)
        moment, shear = m.root_loads(x, ddth, ddq)
        return PlantTruth(t=self.t, u=shape @ x[3:n], u_dot=shape @ x[n + 3:],
                          tip=float(self._tip_row @ x[3:n]), root_moment=moment,
                          root_shear=shear, energy=m.energy(x))

    def energy(self) -> float:
        """Total mechanical energy of the current state [J]."""
        return self.model.energy(self.state)

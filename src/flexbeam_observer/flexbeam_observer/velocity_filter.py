r"""Joint-rate estimate for position-only JointState input (a "dirty derivative").

The observer of eqs. 23-25 needs the measured joint rates θ̇. A driver that publishes positions
only leaves ``JointState.velocity`` empty; the rate is then estimated from the sampled θ by a
second-order low-pass differentiator,

.. math::

    \hat{\dot\theta}(s) = \frac{s\,\omega_c^2}{s^2 + \sqrt{2}\,\omega_c s + \omega_c^2}
    \,\theta(s), \qquad \omega_c = 2\pi f_c,

i.e. the derivative of θ passed through a Butterworth low-pass of cut-off ``f_c``
(``observer.velocity_filter_hz``). Its rate estimate lags the true rate by about
√2/ω_c (4.5 ms at 50 Hz) and is unbiased for a ramp.

Between two samples θ is interpolated linearly (first-order hold), and the filter is
discretised exactly for each interval, so non-uniform sample times need no special care.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from flexbeam_sim.model.compiled import available

FloatArray = NDArray[np.float64]


class VelocityFilter:
    """Second-order low-pass differentiator for each joint, fed with timestamped θ samples.

    Cut-off f_c = ``cutoff_hz`` [Hz] > 0; the filter starts at rest (θ̇ estimate 0) at the first
    sample θ(t0) = ``initial_position`` [rad]. The state per joint is ``z = (y, v)`` with
    ``ẏ = v`` and ``v̇ = ω_c² (θ(t) − y) − √2 ω_c v``; ``v`` is the rate estimate [rad/s]. For
    θ(t) = θ_k + s (t − t_k) on the interval the solution is exact: the 4×4 augmented matrix
    ``[[F, g, 0], [0, 0, 1], [0, 0, 0]]`` with ``F = [[0, 1], [−ω², −√2 ω]]`` and
    ``g = (0, ω²)`` is exponentiated once per interval (it is the same for all joints).
    """

    def __init__(self, cutoff_hz: float, initial_position: NDArray[np.float64]) -> None:
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            msg = f'velocity filter cut-off must be a positive frequency, got {cutoff_hz!r} Hz'
            raise ValueError(msg)
        self._omega = 2.0 * math.pi * cutoff_hz
        # The per-joint state as Python floats: for three joints scalar arithmetic costs a
        # fraction of the numpy calls (the observer's hot path, docs/observer.md "Two paths").
        self._position: list[float] = np.array(initial_position, dtype=float).tolist()
        self._y = list(self._position)
        self._v = [0.0] * len(self._y)
        self._dt = math.nan
        self._transition = np.eye(4)
        self._rows: list[float] = []

    @property
    def rate(self) -> FloatArray:
        """The current rate estimate dθ/dt [rad/s], shape (n,)."""
        return np.array(self._v)

    def update(self, dt: float, position: NDArray[np.float64]) -> FloatArray:
        """Advance by ``dt`` [s] to the new sample θ [rad]; return the rate estimate [rad/s]."""
        end_positions = np.asarray(position, dtype=float).tolist()
        if not abs(dt - self._dt) <= 1e-9 * dt:
            # Uniform sampling reuses the last interval's transition matrix: differences of
            # stamps like k/rate vary by a few ulps of t (3.6e-12 relative at t = 10 s, and
            # growing with t); a relative change of 1e-9 in h changes the rate by ~1e-9 of it.
            self._set_interval(dt)
        # Each joint's augmented state is (y, v, θ at the interval start, slope); only the
        # first two rows of the transition are needed.
        y_new, v_new = [], []
        for y, v, start, end in zip(self._y, self._v, self._position, end_positions, strict=True):
            y_next, v_next = filter_step(self._rows, y, v, start, end, dt)
            y_new.append(y_next)
            v_new.append(v_next)
        self._y, self._v, self._position = y_new, v_new, end_positions
        return np.array(v_new)

    def update_many(self, dts: FloatArray, positions: FloatArray) -> FloatArray:
        """K updates in one call: row k is ``update(dts[k], positions[k])``, bit for bit.

        With numba (extra ``fast``) the samples run in one compiled loop, which stops only
        where `update` would compute a new transition matrix; without it, `update` per sample.
        """
        count = dts.shape[0]
        rates = np.empty((count, len(self._v)))
        run = _compiled_run()
        if run is None:
            for k in range(count):
                rates[k] = self.update(float(dts[k]), positions[k])
            return rates
        # The per-joint state (y, v, θ at the interval start) as the kernel's rows.
        state = np.array([self._y, self._v, self._position], dtype=np.float64)
        steps = np.ascontiguousarray(dts, dtype=np.float64)
        ends = np.ascontiguousarray(positions, dtype=np.float64)
        k = 0
        while k < count:
            dt = float(steps[k])
            if not abs(dt - self._dt) <= 1e-9 * dt:
                self._set_interval(dt)
            k = run(np.array(self._rows), self._dt, steps, ends, k, state, rates)
        self._y, self._v, self._position = (row.tolist() for row in state)
        return rates

    def _set_interval(self, dt: float) -> None:
        self._dt, self._transition = dt, self._transition_matrix(dt)
        self._rows = self._transition[:2].ravel().tolist()

    def _transition_matrix(self, dt: float) -> FloatArray:
        w = self._omega
        augmented = np.zeros((4, 4))
        augmented[0, 1] = 1.0
        augmented[1, 0] = -w * w
        augmented[1, 1] = -math.sqrt(2.0) * w
        augmented[1, 2] = w * w
        augmented[2, 3] = 1.0
        result: FloatArray = expm(augmented * dt)
        return result


def filter_step(rows: Sequence[float] | FloatArray, y: float, v: float, begin: float, end: float,
                dt: float) -> tuple[float, float]:
    """One joint's filter over one interval: (y, v) at its end (`VelocityFilter.update`).

    ``rows`` are the first two rows of the transition matrix for the interval, flattened (8
    values); (y, v) the filter state, θ from ``begin`` to ``end`` [rad] over ``dt`` [s] (the
    slope held over the interval). The one home of the filter's arithmetic: `update`, the
    compiled batch `_run` and the compiled loop (flexbeam_bringup.compiled_loop) call it.
    """
    slope = (end - begin) / dt
    return (rows[0] * y + rows[1] * v + rows[2] * begin + rows[3] * slope,
            rows[4] * y + rows[5] * v + rows[6] * begin + rows[7] * slope)


# The step `_run` calls: `filter_step`, compiled by `_compiled_run` (compiled_loop inlines it).
_step = filter_step


def _run(rows: FloatArray, dt_ref: float, dts: FloatArray, positions: FloatArray, start: int,
         state: FloatArray, rates: FloatArray) -> int:
    """`VelocityFilter.update`'s arithmetic from sample ``start`` on, while its matrix holds.

    ``rows`` are the transition's first two rows for the interval ``dt_ref``, flattened
    (`filter_step`, compiled as ``_step``); ``state`` is
    (y, v, θ at the interval start) per joint, updated in place; the rate after sample k goes
    to ``rates[k]``. Returns the first sample that needs a new matrix (K: none). The same
    operations in the same order as the Python loop (no fast-math), so the same numbers.
    """
    for k in range(start, dts.shape[0]):
        dt = dts[k]
        if not abs(dt - dt_ref) <= 1e-9 * dt:
            return k
        for j in range(state.shape[1]):
            end = positions[k, j]
            state[0, j], state[1, j] = _step(rows, state[0, j], state[1, j], state[2, j], end,
                                             dt)
            state[2, j] = end
            rates[k, j] = state[1, j]
    return int(dts.shape[0])


_COMPILED: list[Any] = []


def _compiled_run() -> Any:
    # `_run` compiled with numba (cached on disk), or None without numba.
    if not _COMPILED:
        if available():
            from numba import njit

            global _step
            _step = njit(cache=True)(filter_step)
            _COMPILED.append(njit(cache=True)(_run))
        else:
            _COMPILED.append(None)
    return _COMPILED[0]

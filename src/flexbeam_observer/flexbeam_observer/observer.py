r"""The infinite-dimensional observer of eqs. 22-25, with the sign of eq. 23 corrected.

The observer runs its own copy of the arm + beam model (`flexbeam_sim.model.ArmBeamModel`,
possibly with parameters different from the plant's) and is driven by the measured joint
signals θ, θ̇ and torques τ. Discretised like the plant (model notes 6), its equations are

.. math::

    \begin{bmatrix} M(θ)+M_t(θ) & M_{θq}(θ) \\ M_{θq}^T & m_q I \end{bmatrix}
    \begin{bmatrix} \ddot{\hat θ} \\ \ddot{\hat q} \end{bmatrix} =
    \begin{bmatrix} τ - G(θ) - C(θ,θ̇)\dot{\hat θ} - (p·\dot{\hat q}) W(θ) θ̇
        - (\dot{\tilde α}(θ,θ̇)·\dot{\hat θ})(m_0 \tilde α + S_1 1)
        - s\,[k_d(\dot{\hat θ} - θ̇) + k_p(\hat θ - θ)] \\
      -(\dot{\tilde α}(θ,θ̇)·\dot{\hat θ}) p - K \hat q \end{bmatrix}

with every coefficient matrix at the **measured** θ, θ̇ and the velocities the observer's. The
sign s = +1 (``observer.injection_sign: corrected``, the default) gives the error equations
(26)-(28), ``M θ̃̈ + … + kd θ̃̇ + kp θ̃ = 0``; s = −1 is eq. 23 as printed, whose error system
is unstable (model notes 11 #12). The ``injected`` variant adds ``L (y − H x̂)`` with
y = (θ, θ̇) to every observer state (`flexbeam_observer.injection_design`).

Time stepping. Between two samples t_k < t_{k+1} the measured θ, θ̇ are taken at the
interval's midpoint (the mean of the two samples, i.e. linear interpolation evaluated at the
midpoint) and the torque given with sample k is held (zero-order hold, as the plant applies
it). With the coefficients frozen, the right-hand side g(x̂) is affine in the observer state
x̂ for the paper kinematics, so one exponential step

.. math::

    \hat x_{k+1} = \hat x_k + h\,φ_1(hJ)\,g(\hat x_k), \qquad φ_1(z) = (e^z - 1)/z,

with J = ∂g/∂x̂ is the exact solution of the frozen problem and second order in h overall. It
is unconditionally stable, so the stiff beam modes (3.5e3 rad/s at N = 8) need no sub-steps
and are not damped numerically. With the model's floating-frame or stiffening terms on, g is
mildly nonlinear in q̂ and the same formula is the exponential Rosenbrock-Euler method.

References
----------
.. [1] Dynamic modeling and infinite-dimensional observer-based control for manipulation of
   flexible beam by a multi-link robot, Complex & Intelligent Systems 9:3249-3260 (2023).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from flexbeam_msgs_py.errors import MessageError
from flexbeam_observer.compiled import update_kernel
from flexbeam_observer.error_poles import ErrorPoles
from flexbeam_observer.estimate import BatchEstimates, Estimate
from flexbeam_observer.injection_design import design_injection_gain
from flexbeam_observer.velocity_filter import VelocityFilter
from flexbeam_sim.integrators import DEFAULT_MAX_SUBSTEPS, check_substeps
from flexbeam_sim.model import ArmBeamModel

FloatArray = NDArray[np.float64]

#: Output-injection sign s of eq. 23: corrected (gives eqs. 26-28) or as printed.
INJECTION_SIGNS: Mapping[str, float] = {'corrected': 1.0, 'printed': -1.0}

# Probe size of the one-sided differences that give J = ∂g/∂x̂ when the observer model has
# floating-frame or stiffening terms (g then mildly nonlinear in q̂) [SI units of each state].
_PROBE = 1e-4

# Longest interval the compiled update integrates [s]: its Taylor products grow linearly with
# h (≈ 1.4e3 at N = 8 for 0.1 s), scipy's scaling and squaring only like log h, so a longer
# interval (a gap the input guard did not turn into a restart) takes the numpy path.
_KERNEL_MAX_STEP = 0.1

_POSITION_ONLY_NOTICE = (
    'observer: JointState carries no velocity; θ̇ is estimated by a second-order low-pass '
    'differentiator at observer.velocity_filter_hz = {hz:g} Hz (lag ≈ {lag:.2g} ms)'
)


@dataclass(frozen=True, eq=False)
class ObserverConfig:
    """
    Observer settings (paper Table 2 and the ``observer.*`` parameters of the schema).

    Injection gains kp [N m/rad], kd [N m s/rad]; ``initial_offset`` θ̂(0) − θ(0) [rad] (the
    paper gives none; the default 0.05 rad per joint is ours, model notes 11 #22);
    ``design_positions`` θd [rad], the rest pose where the error system is linearised for the
    ``injected`` design and `Observer.error_poles` (``controller.target_positions``);
    ``injection_sign`` corrected or printed (eq. 23); ``variant`` paper or injected;
    ``velocity_filter_hz`` [Hz], the rate estimate's cut-off for position-only samples;
    ``injected_decay_rate`` α [1/s] guaranteed for every error pole and
    ``injected_measurement_weight`` r, the LQE noise intensity, of the ``injected`` design;
    ``kernels`` (``sim.kernels``): the compiled update (`flexbeam_observer.compiled`) or numpy.
    """

    kp: FloatArray
    kd: FloatArray
    initial_offset: FloatArray
    design_positions: FloatArray
    injection_sign: str
    variant: str
    velocity_filter_hz: float
    injected_decay_rate: float
    injected_measurement_weight: float
    kernels: str = 'auto'

    def __post_init__(self) -> None:
        if self.injection_sign not in INJECTION_SIGNS:
            msg = (
                f'observer.injection_sign must be corrected or printed, '
                f'got {self.injection_sign!r}'
            )
            raise ValueError(msg)
        if self.variant not in ('paper', 'injected'):
            msg = f'observer.variant must be paper or injected, got {self.variant!r}'
            raise ValueError(msg)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> ObserverConfig:
        """Read the ``observer.*`` parameters and ``controller.target_positions``."""
        return cls(
            kp=np.array(params['observer.kp'], dtype=float),
            kd=np.array(params['observer.kd'], dtype=float),
            initial_offset=np.array(params['observer.initial_offset'], dtype=float),
            injection_sign=str(params['observer.injection_sign']),
            variant=str(params['observer.variant']),
            velocity_filter_hz=float(params['observer.velocity_filter_hz']),
            design_positions=np.array(params['controller.target_positions'], dtype=float),
            injected_decay_rate=float(params['observer.injected_decay_rate']),
            injected_measurement_weight=float(params['observer.injected_measurement_weight']),
            kernels=str(params['sim.kernels']),
        )


class Observer:
    """
    Observer of eqs. 22-25 (sign corrected) on its own `ArmBeamModel`.

    ``model`` (its N and parameters may differ from the plant's); ``params``: the parameters
    (``observer.*``, ``controller.target_positions``; ``sim.rate_hz`` and ``sim.max_substeps``
    bound the stiffness of ``model``, `check_substeps`) or a ready config (no such check).
    `update` is called once per sample. The first sample initialises θ̂ = θ + initial offset,
    dθ̂/dt = 0, û = ∂û/∂t = 0. A rejected sample (`MessageError`) leaves the state unchanged.
    """

    def __init__(self, model: ArmBeamModel, params: Mapping[str, Any] | ObserverConfig) -> None:
        if not isinstance(params, ObserverConfig):
            # The exponential step's cost grows with ω_max dt as the plant's sub-steps do: a
            # design model too stiff for the rate would hang every update (issue 14, item 4).
            check_substeps(model, 1.0 / float(params.get('sim.rate_hz', 1000.0)),
                           int(params.get('sim.max_substeps', DEFAULT_MAX_SUBSTEPS)),
                           scope='observer.')
        self.model = model
        self.config = (
            params
            if isinstance(params, ObserverConfig)
            else ObserverConfig.from_parameters(params)
        )
        n = model.n_dof
        self._n = n
        # g is affine in x̂ (exact Jacobian from the model) unless these terms are on.
        self._affine = not (model.params.floating_frame or model.params.geometric_stiffening)
        self._sign = INJECTION_SIGNS[self.config.injection_sign]
        # y = H x̂: the measured quantities θ (rows 0-2) and θ̇ (rows 3-5) of the state.
        self._H = np.zeros((6, 2 * n))
        self._H[:3, :3] = np.eye(3)
        self._H[3:, n : n + 3] = np.eye(3)
        # Constant parts of the exact Jacobian (paper kinematics), built once: the hot path
        # then only fills the configuration-dependent blocks (docs/performance.md).
        self._force_template = np.zeros((n, 2 * n + 1))
        self._force_template[:3, :3] = -self._sign * np.diag(self.config.kp)
        self._kd_block = -self._sign * np.diag(self.config.kd)
        self._mass_template = np.zeros((n, n))
        self._mass_template[3:, 3:] = model.m_q * np.eye(model.n_modes)
        self._jac_template = np.zeros((2 * n, 2 * n))
        self._jac_template[:n, n:] = np.eye(n)
        self._L = np.zeros((2 * n, 6))
        self._LH = np.zeros((2 * n, 2 * n))
        if self.config.variant == 'injected':
            self._L = self._design_gain()
            self._LH = self._L @ self._H
        # The compiled update (numba, paper kinematics): the same step and estimate to
        # round-off; None: the numpy path (sim.kernels).
        self._kernel = update_kernel(
            model,
            self._sign,
            self.config.kp,
            self.config.kd,
            self._L if self.config.variant == 'injected' else None,
            self.config.design_positions,
            self.config.kernels,
        )
        self._sample = np.zeros(19)
        self._x: FloatArray | None = None
        self._t = -math.inf
        self._theta = np.zeros(3)
        self._dtheta = np.zeros(3)
        self._tau = np.zeros(3)
        self._filter: VelocityFilter | None = None
        self._notice: str | None = None
        self._notice_given = False

    # ----------------------------------------------------------------------------- public API

    @property
    def initialised(self) -> bool:
        """Whether a first sample has been accepted."""
        return self._x is not None

    @property
    def t(self) -> float:
        """Time of the last accepted sample [s] (−inf before the first)."""
        return self._t

    @property
    def state(self) -> FloatArray:
        """Observer state x̂ = [θ̂, q̂, dθ̂/dt, q̂̇] (a copy)."""
        if self._x is None:
            msg = 'observer has no state before its first sample'
            raise RuntimeError(msg)
        return self._x.copy()

    def take_notice(self) -> str | None:
        """Return a one-time message for the user (e.g. position-only input), else None."""
        if self._notice is None or self._notice_given:
            return None
        self._notice_given = True
        return self._notice

    def update(
        self, t: float, theta: ArrayLike, dtheta: ArrayLike | None, tau: ArrayLike
    ) -> Estimate:
        """
        Advance the observer to the sample at time t [s] and return the estimate there.

        Measured θ [rad], θ̇ [rad/s] (None or empty for position-only input: the velocity
        filter estimates it and `take_notice` says so once), τ [N m] applied from t on (held
        until the next sample). `MessageError`, the state unchanged, if a value is not finite,
        has the wrong length, or t is not after the last sample.
        """
        t, theta_m, dtheta_m, tau_m = self._validate(t, theta, dtheta, tau)
        x = self._x
        started = x is not None
        velocity_estimated = dtheta_m is None
        dt = 0.0
        previous_theta, previous_dtheta, tau_held = self._theta, self._dtheta, self._tau
        compiled = self._kernel is not None and (x is None or t - self._t <= _KERNEL_MAX_STEP)
        if x is None:
            self._start(t, theta_m, dtheta_m, tau_m)
        else:
            dt = t - self._t
            assert self._filter is not None
            filtered = self._filter.update(dt, theta_m)
            rate = filtered if dtheta_m is None else dtheta_m
            if not compiled:
                # θ, θ̇ at the interval's midpoint (the kernel forms the same means itself).
                theta_mid = 0.5 * (previous_theta + theta_m)
                dtheta_mid = 0.5 * (previous_dtheta + rate)
                self._x = self._step(x, dt, theta_mid, dtheta_mid, tau_held)
            self._t = t
            self._theta, self._dtheta = theta_m, rate
        if velocity_estimated and self._notice is None:
            self._note_position_only()
        # The estimate's accelerations and root loads use the torque held over the interval
        # that ends at t (the plant's truth does the same); the first sample has only τ.
        estimate_tau = tau_held if started else tau_m
        if not compiled:
            estimate = self._estimate(velocity_estimated, estimate_tau)
        else:
            sample = self._sample
            sample[0] = dt
            sample[1:4], sample[4:7], sample[7:10] = previous_theta, previous_dtheta, tau_held
            sample[10:13], sample[13:16], sample[16:19] = self._theta, self._dtheta, estimate_tau
            estimate = self._compiled_update(velocity_estimated)
        self._tau = tau_m
        return estimate

    def update_many(
        self,
        t: ArrayLike,
        theta: ArrayLike,
        dtheta: ArrayLike | None,
        tau: ArrayLike,
        restarts: Sequence[int] = (),
        field_mask: ArrayLike | None = None,
    ) -> BatchEstimates:
        """
        K samples in one call: the same as `update` (or `restart`) sample by sample.

        Sample k is ``update(t[k], theta[k], dtheta[k], tau[k])``, or, for k in ``restarts``,
        ``restart(t[k], theta[k], dtheta[k])`` (as `flexbeam eval` after a gap; the estimate
        there is the restart state and zero root loads). The observer ends in the state K such
        calls leave, bit for bit; with the compiled kernel the updates between restarts run in
        one compiled call, and so does the velocity filter (`VelocityFilter.update_many`).

        Times t [s] strictly increasing; rows θ [rad], θ̇ [rad/s] (None: position-only), τ
        [N m] as in `update`. Returns θ̂, dθ̂/dt at every sample and the beam (q̂, q̂̇, root
        loads) at those ``field_mask`` flags (default none). `MessageError` naming the first
        invalid sample; nothing is applied then.
        """
        times, positions, rates, torques = self._validate_many(t, theta, dtheta, tau)
        count = times.size
        n, size = self._n, 2 * self._n
        mask = np.zeros(count, dtype=bool) if field_mask is None else np.asarray(field_mask)
        if mask.shape != (count,):
            msg = f'field_mask must have {count} values, got shape {mask.shape}'
            raise MessageError(msg)
        # Every row is written before it is read: the kernel fills whole rows, `_store` and the
        # restarts below the columns read back (x̂ and the root loads).
        outs = np.empty((count, size + n + 5))
        restart_at = sorted({int(k) for k in restarts})
        bounds = [k for k in restart_at if 0 <= k < count]
        start = 0
        for stop in [*bounds, count]:
            self._run_segment(start, stop, times, positions, rates, torques, outs)
            if stop < count:
                # Restart sample: θ̂ = θ, θ̂̇ = θ̇ (0 if None), q̂ = q̂̇ = 0, root loads 0.
                rate = None if rates is None else rates[stop]
                self.restart(times[stop], positions[stop], rate)
                assert self._x is not None
                outs[stop, :size] = self._x
                outs[stop, size + n : size + n + 2] = 0.0
            start = stop + 1
        index = np.flatnonzero(mask)
        rows = outs[index]
        return BatchEstimates(
            t=times,
            theta=_rows_copy(outs[:, :3]),
            dtheta=_rows_copy(outs[:, n : n + 3]),
            field_index=index,
            q=rows[:, 3:n].copy(),
            dq=rows[:, n + 3 : size].copy(),
            root_moment=rows[:, size + n].copy(),
            root_shear=rows[:, size + n + 1].copy(),
        )

    def _run_segment(
        self,
        start: int,
        stop: int,
        times: FloatArray,
        positions: FloatArray,
        rates: FloatArray | None,
        torques: FloatArray,
        outs: FloatArray,
    ) -> None:
        # Samples start..stop-1 by `update`; those after the first of an initialised observer
        # in one compiled call when the kernel is on and every interval is short enough.
        size = 2 * self._n
        k = start
        if k < stop and (self._x is None or self._kernel is None):
            self._store(
                k, self.update(*self._sample_at(k, times, positions, rates, torques)), outs
            )
            k += 1
        if k >= stop:
            return
        steps = np.diff(np.concatenate(([self._t], times[k:stop])))
        if self._kernel is None or steps.max() > _KERNEL_MAX_STEP:
            for j in range(k, stop):
                sample = self._sample_at(j, times, positions, rates, torques)
                self._store(j, self.update(*sample), outs)
            return
        # The rates the updates would use (the filter runs at every sample, as in `update`,
        # so that a later position-only sample finds it where the per-sample loop leaves it).
        assert self._filter is not None
        filtered = self._filter.update_many(steps, positions[k:stop])
        used = filtered if rates is None else rates[k:stop]
        samples = np.empty((stop - k, 19))
        samples[:, 0] = steps
        samples[0, 1:4], samples[0, 4:7], samples[0, 7:10] = self._theta, self._dtheta, self._tau
        # Row k: [h, θ_k−1, θ̇_k−1, τ held, θ_k, θ̇_k, τ held] (`update`'s sample).
        for columns, block in (
            (slice(1, 4), positions[k : stop - 1]),
            (slice(4, 7), used[:-1]),
            (slice(7, 10), torques[k : stop - 1]),
        ):
            _assign_rows(samples[1:, columns], block)
        _assign_rows(samples[:, 10:13], positions[k:stop])
        _assign_rows(samples[:, 13:16], used)
        _assign_rows(samples[:, 16:19], samples[:, 7:10])
        assert self._x is not None
        self._kernel.many(samples, self._x, outs[k:stop])
        self._x = outs[stop - 1, :size].copy()
        self._t = float(times[stop - 1])
        self._theta = positions[stop - 1].copy()
        self._dtheta = used[-1].copy()
        self._tau = torques[stop - 1].copy()
        if rates is None and self._notice is None:
            self._note_position_only()

    def _note_position_only(self) -> None:
        hz = self.config.velocity_filter_hz
        lag = 1e3 * math.sqrt(2.0) / (2.0 * math.pi * hz)
        self._notice = _POSITION_ONLY_NOTICE.format(hz=hz, lag=lag)

    @staticmethod
    def _sample_at(
        k: int,
        times: FloatArray,
        positions: FloatArray,
        rates: FloatArray | None,
        torques: FloatArray,
    ) -> tuple[float, FloatArray, FloatArray | None, FloatArray]:
        return float(times[k]), positions[k], None if rates is None else rates[k], torques[k]

    def _store(self, k: int, estimate: Estimate, outs: FloatArray) -> None:
        n, size = self._n, 2 * self._n
        outs[k, :size] = estimate.state
        outs[k, size + n] = estimate.root_moment
        outs[k, size + n + 1] = estimate.root_shear

    def _validate_many(
        self, t: ArrayLike, theta: ArrayLike, dtheta: ArrayLike | None, tau: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray]:
        # The checks of `_validate` on whole arrays; the first bad sample is named.
        try:
            times = np.array(t, dtype=float).reshape(-1)
            # C order whatever the input's layout: `_run_segment` copies whole rows.
            arrays = [
                None if a is None else np.array(a, dtype=float, order='C')
                for a in (theta, dtheta, tau)
            ]
        except (TypeError, ValueError) as err:
            msg = f'samples must be numbers: {err}'
            raise MessageError(msg) from None
        count = times.size
        for name, array in zip(('position', 'velocity', 'effort'), arrays, strict=True):
            if array is not None and array.shape != (count, 3):
                msg = f'{name} must have shape ({count}, 3), one row per sample, got {array.shape}'
                raise MessageError(msg)
        positions, rates, torques = arrays
        assert positions is not None
        assert torques is not None
        for name, array in (
            ('sample time', times[:, None]),
            ('position', positions),
            ('velocity', rates),
            ('effort', torques),
        ):
            if array is not None and not np.isfinite(array).all():
                k = int(np.flatnonzero(~np.isfinite(array).all(axis=1))[0])
                msg = f'sample {k}: {name} must be finite, got {array[k].tolist()}'
                raise MessageError(msg)
        previous = np.concatenate(([self._t if self._x is not None else -math.inf], times))
        later = np.diff(previous) > 0.0
        if not later.all():
            k = int(np.flatnonzero(~later)[0])
            msg = (
                f'sample {k}: time {times[k]!r} s is not after the previous one, {previous[k]!r} s'
            )
            raise MessageError(msg)
        return times, positions, rates, torques

    def restart(
        self,
        t: float,
        theta: ArrayLike,
        dtheta: ArrayLike | None = None,
        tau: ArrayLike | None = None,
    ) -> None:
        """
        Restart after a gap in the input: θ̂ = θ, dθ̂/dt = θ̇ (0 if None), q̂ = q̂̇ = 0.

        No initial offset is applied. ``tau`` is the torque applied from t on (zero if None).
        `MessageError` if the sample is invalid (the state is then unchanged).
        """
        theta_m = _joint_vector('position', theta)
        state = self.model.state(
            theta_m,
            dtheta=None
            if dtheta is None or np.size(dtheta) == 0
            else _joint_vector('velocity', dtheta),
        )
        self.reset(t, state, theta_m, dtheta, tau)

    def reset(
        self,
        t: float,
        state: ArrayLike,
        theta: ArrayLike,
        dtheta: ArrayLike | None = None,
        tau: ArrayLike | None = None,
    ) -> None:
        """
        Start from x̂ = [θ̂, q̂, dθ̂/dt, q̂̇] at the sample (t, θ, θ̇, τ) (restarts, studies).

        θ̇ None for position-only input, τ [N m] applied from t on (zero if None).
        `MessageError` if the sample or the state is invalid (the observer is then unchanged).
        """
        t, theta_m, dtheta_m, tau_m = self._validate(
            t, theta, dtheta, np.zeros(3) if tau is None else tau, check_time=False
        )
        x = np.array(state, dtype=float)
        if x.shape != (2 * self._n,) or not np.all(np.isfinite(x)):
            msg = f'observer state must be {2 * self._n} finite values, got shape {x.shape}'
            raise MessageError(msg)
        self._x = x
        self._t = t
        self._theta = theta_m
        self._dtheta = np.zeros(3) if dtheta_m is None else dtheta_m
        self._tau = tau_m
        self._filter = VelocityFilter(self.config.velocity_filter_hz, theta_m)

    def error_matrix(self, theta: ArrayLike, dtheta: ArrayLike | None = None) -> FloatArray:
        """
        Matrix A of the error system ė = A e, e = x − x̂, at measured θ, θ̇ (eqs. 26-30).

        The observer's right-hand side is affine in x̂ with coefficients at the measured
        signals, and equals the plant's when x̂ = x (same model), so the error obeys
        ė = g(x) − g(x̂) = J e exactly, J = ∂g/∂x̂ (with −L H for the ``injected`` variant).
        With θ̇ = 0 (the default, arm at rest) it is time-invariant.
        """
        theta_c = np.asarray(theta, dtype=float)
        dtheta_c = np.zeros(3) if dtheta is None else np.asarray(dtheta, dtype=float)
        # Linearisation point: the beam's static deflection there (zero without weight); it
        # matters only for the floating-frame / stiffening terms, the rest is affine.
        q_eq = self.model.locked_static_deflection(theta_c)
        x_eq = self.model.state(theta_c, q_eq, dtheta=dtheta_c)
        return self._jacobian(x_eq, theta_c, dtheta_c, np.zeros(3))[0]

    def error_poles(self, theta: ArrayLike | None = None) -> ErrorPoles:
        """Poles of the error system with the arm at rest at θ (default θd) [1/s]."""
        pose = self.config.design_positions if theta is None else theta
        return ErrorPoles.from_matrix(self.error_matrix(pose))

    def error_energy(self, x_true: ArrayLike) -> float:
        r"""
        Energy Ea of the estimate error (eq. 35) against a true state, at the last sample.

        .. math::

            E_a = ½∫_0^l (ρK \dot{\tilde z}^2 + EI \tilde u''^2) dr
                + ½ \dot{\tilde θ}^T M(θ) \dot{\tilde θ} + ½ \tilde θ^T k_p \tilde θ

        Discretised, ½∫ρK ż̃² dr + ½ θ̃̇ᵀ M θ̃̇ = ½ ẽ_vᵀ M_full(θ) ẽ_v with the velocity error
        ẽ_v = (θ̃̇, q̃̇) and ½∫EI ũ''² dr = ½ Σ K_j q̃_j². Needs the true beam state, so it is
        an evaluation quantity, not part of the online `Estimate`. ``x_true`` is in the
        observer's discretisation; Ea [J], with M at the last measured θ.
        """
        e = np.asarray(x_true, dtype=float) - self.state
        n = self._n
        mass = self.model.mass_matrix(self._theta, np.zeros(self.model.n_modes))
        ev = e[n:]
        return float(
            0.5 * ev @ mass @ ev
            + 0.5 * self.model.K @ (e[3:n] ** 2)
            + 0.5 * self.config.kp @ (e[:3] ** 2)
        )

    # ----------------------------------------------------------------------------- internals

    def _validate(
        self,
        t: float,
        theta: ArrayLike,
        dtheta: ArrayLike | None,
        tau: ArrayLike,
        check_time: bool = True,
    ) -> tuple[float, FloatArray, FloatArray | None, FloatArray]:
        try:
            t = float(t)
        except (TypeError, ValueError):
            msg = f'sample time must be a number, got {t!r}'
            raise MessageError(msg) from None
        if not math.isfinite(t):
            msg = f'sample time must be finite, got {t!r}'
            raise MessageError(msg)
        if check_time and self._x is not None and not t > self._t:
            msg = f'sample time {t!r} s is not after the previous sample at {self._t!r} s'
            raise MessageError(msg)
        theta_m = _joint_vector('position', theta)
        tau_m = _joint_vector('effort', tau)
        dtheta_m = None
        if dtheta is not None and np.size(dtheta) > 0:
            dtheta_m = _joint_vector('velocity', dtheta)
        return t, theta_m, dtheta_m, tau_m

    def _start(
        self, t: float, theta: FloatArray, dtheta: FloatArray | None, tau: FloatArray
    ) -> None:
        # Eq. 22-25 initial conditions: θ̂(0) = θ(0) + offset, dθ̂/dt(0) = 0, û = ∂û/∂t = 0.
        x = np.zeros(2 * self._n)
        x[:3] = theta + self.config.initial_offset
        self.reset(t, x, theta, dtheta, tau)

    def rhs(
        self, x: FloatArray, theta_c: FloatArray, dtheta_c: FloatArray, tau: FloatArray
    ) -> FloatArray:
        """
        Right-hand side g(x̂) = dx̂/dt of eqs. 23-25 (and the L injection of ``injected``).

        Coefficients at the measured θ_c [rad], θ̇_c [rad/s], against which the injection
        acts; τ [N m]. With x̂ the plant state and θ_c, θ̇_c its θ, θ̇, this is
        ``model.rhs(x, τ)``.
        """
        n = self._n
        theta, q, dtheta, dq = x[:3], x[3:n], x[n : n + 3], x[n + 3 :]
        ddtheta, ddq = self.model.accelerations(
            theta, q, dtheta, dq, tau, theta_c=theta_c, dtheta_c=dtheta_c,
            joint_force=self._injection(x, theta_c, dtheta_c),
        )
        g = np.concatenate((dtheta, dq, ddtheta, ddq))
        if self.config.variant == 'injected':
            g += self._L @ (np.concatenate((theta_c, dtheta_c)) - self._H @ x)
        return g

    def _injection(self, x: FloatArray, theta_c: FloatArray, dtheta_c: FloatArray) -> FloatArray:
        # s[kd(θ̂̇ − θ̇) + kp(θ̂ − θ)] of eq. 23, moved to the left-hand side.
        n = self._n
        result: FloatArray = self._sign * (
            self.config.kd * (x[n : n + 3] - dtheta_c) + self.config.kp * (x[:3] - theta_c)
        )
        return result

    def _jacobian(
        self, x: FloatArray, theta_c: FloatArray, dtheta_c: FloatArray, tau: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """J = ∂g/∂x̂ at x and g(x)."""
        if not self._affine:
            return self._jacobian_by_differences(x, theta_c, dtheta_c, tau)
        # Paper kinematics: M_full(θc) ẍ̂ = r with r affine in x̂; ∂r/∂(q̂, θ̂̇, q̂̇) from the
        # model, ∂r/∂θ̂ and the kd part of ∂r/∂θ̂̇ from the injection (−s kp, −s kd on r_θ).
        model, n = self.model, self._n
        theta, q, dtheta, dq = x[:3], x[3:n], x[n : n + 3], x[n + 3 :]
        m_tt, m_tq, r_th, r_q = model.generalized_forces(
            theta, q, dtheta, dq, tau, theta_c=theta_c, dtheta_c=dtheta_c,
            joint_force=self._injection(x, theta_c, dtheta_c),
        )
        mass = self._mass_template.copy()
        mass[:3, :3], mass[:3, 3:], mass[3:, :3] = m_tt, m_tq, m_tq.T
        d_q, d_dth, d_dq = model.force_jacobian(theta_c, dtheta_c)
        force = self._force_template.copy()
        force[:, 3:n] = d_q
        force[:, n : n + 3] = d_dth
        force[:3, n : n + 3] += self._kd_block
        force[:, n + 3 : 2 * n] = d_dq
        force[:3, 2 * n] = r_th
        force[3:, 2 * n] = r_q
        solved = np.linalg.solve(mass, force)
        jac = self._jac_template.copy()
        jac[n:] = solved[:, : 2 * n]
        g0: FloatArray = np.concatenate((dtheta, dq, solved[:, 2 * n]))
        if self.config.variant == 'injected':
            jac -= self._LH
            g0 += self._L @ (np.concatenate((theta_c, dtheta_c)) - self._H @ x)
        return jac, g0

    def _jacobian_by_differences(
        self, x: FloatArray, theta_c: FloatArray, dtheta_c: FloatArray, tau: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        # Floating-frame / stiffening terms make g nonlinear in q̂: one-sided differences
        # (the exponential step is then the exponential Rosenbrock-Euler method).
        g0 = self.rhs(x, theta_c, dtheta_c, tau)
        size = x.size
        jac = np.empty((size, size))
        for i in range(size):
            probe = x.copy()
            probe[i] += _PROBE
            jac[:, i] = (self.rhs(probe, theta_c, dtheta_c, tau) - g0) / _PROBE
        return jac, g0

    def _step(
        self, x: FloatArray, dt: float, theta_c: FloatArray, dtheta_c: FloatArray, tau: FloatArray
    ) -> FloatArray:
        """One exponential step x̂ + h φ1(hJ) g(x̂) via the augmented matrix exponential."""
        jac, g0 = self._jacobian(x, theta_c, dtheta_c, tau)
        size = x.size
        augmented = np.zeros((size + 1, size + 1))
        augmented[:size, :size] = jac * dt
        augmented[:size, size] = g0 * dt
        result: FloatArray = x + expm(augmented)[:size, size]
        return result

    def _estimate(self, velocity_estimated: bool, tau: FloatArray) -> Estimate:
        assert self._x is not None
        n = self._n
        x = self._x
        theta_c, dtheta_c = self._theta, self._dtheta
        ddtheta, ddq = self.model.accelerations(
            x[:3], x[3:n], x[n : n + 3], x[n + 3 :], tau, theta_c=theta_c, dtheta_c=dtheta_c,
            joint_force=self._injection(x, theta_c, dtheta_c),
        )
        # Force summation over the observer's beam: its kinematics at the measured θ.
        x_loads = x.copy()
        x_loads[:3] = theta_c
        moment, shear = self.model.root_loads(x_loads, ddtheta, ddq)
        joint_load = self.model.F(theta_c, moment / self.model.EI, shear / self.model.EI)
        # One copy of the state; the estimate's arrays are views of it (never of x̂ itself).
        own = x.copy()
        return Estimate.from_trusted(
            t=self._t,
            theta=own[:3],
            dtheta=own[n : n + 3],
            q=own[3:n],
            dq=own[n + 3 :],
            ddtheta=ddtheta,
            ddq=ddq,
            root_moment=moment,
            root_shear=shear,
            joint_load=np.asarray(joint_load, dtype=float),
            velocity_estimated=velocity_estimated,
            model=self.model,
        )

    def _compiled_update(self, velocity_estimated: bool) -> Estimate:
        # Step (h = sample[0] > 0) and estimate in one compiled call; the estimate's arrays are
        # views of a fresh output vector, the state a copy of it.
        assert self._x is not None
        assert self._kernel is not None
        n, size = self._n, 2 * self._n
        out = np.empty(size + n + 5)
        self._kernel(self._sample, self._x, out)
        self._x = out[:size].copy()
        return Estimate.from_trusted(
            t=self._t,
            theta=out[:3],
            dtheta=out[n : n + 3],
            q=out[3:n],
            dq=out[n + 3 : size],
            ddtheta=out[size : size + 3],
            ddq=out[size + 3 : size + n],
            root_moment=float(out[size + n]),
            root_shear=float(out[size + n + 1]),
            joint_load=out[size + n + 2 :],
            velocity_estimated=velocity_estimated,
            model=self.model,
        )

    def _design_gain(self) -> FloatArray:
        """LQE gain of the ``injected`` variant at θd, arm at rest (injection_design)."""
        n = self._n
        theta_d = self.config.design_positions
        x_eq = self.model.state(theta_d, self.model.locked_static_deflection(theta_d))
        paper_error = self._jacobian(x_eq, theta_d, np.zeros(3), np.zeros(3))[0]
        mass = self.model.mass_matrix(theta_d, x_eq[3:n])
        noise_input = np.zeros((2 * n, n))
        noise_input[n:, :] = np.linalg.inv(mass)
        return design_injection_gain(
            paper_error,
            self._H,
            noise_input,
            self.config.injected_decay_rate,
            self.config.injected_measurement_weight,
        )


def _assign_rows(target: FloatArray, source: FloatArray) -> None:
    """``target[...] = source`` for (K, m) float blocks whose rows are contiguous.

    Each row is copied as one item of m values (the same bytes): numpy copies a (K, 3) block
    of a wider array value by value, with a per-row cost (docs/performance.md).
    """
    row = np.dtype((np.void, target.shape[1] * target.itemsize))
    target.view(row)[:, 0] = source.view(row)[:, 0]


def _rows_copy(source: FloatArray) -> FloatArray:
    """Return a C-contiguous copy of a (K, m) block with contiguous rows (`_assign_rows`)."""
    copy = np.empty(source.shape)
    _assign_rows(copy, source)
    return copy


def _joint_vector(name: str, value: ArrayLike) -> FloatArray:
    try:
        # A copy: the observer keeps the samples, the caller may reuse its arrays.
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        msg = f'{name} must be 3 numbers, got {value!r}'
        raise MessageError(msg) from None
    if array.shape != (3,):
        msg = f'{name} must have 3 values (one per joint), got shape {array.shape}'
        raise MessageError(msg)
    # Three Python scalar checks cost a quarter of np.isfinite on the array (hot path).
    a, b, c = values = array.tolist()
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        msg = f'{name} must be finite, got {values}'
        raise MessageError(msg)
    return array

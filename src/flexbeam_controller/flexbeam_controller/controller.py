r"""The observer-based independent joint controller of eq. 51, and its `damping` variant.

τ = −k1 e − k2 ė − k3 ė ‖F̂‖² + G(θ) [+ τ_b], e = θ − θd, ė = θ̇, F̂ = F(θ, û''(0), û'''(0))
(A16-A18). docs/controller.md gives the reading of the law ("The law (eq. 51)"), the k3 term's
algebraic loop and how :meth:`Controller.torque` solves it, the k3 filter
(``controller.k3_filter_hz``), ``controller.gravity: matched`` and the damping variant's
τ_b = −K_b [q̂ − q_static(θ); q̂̇] with its washout (``controller.damping.washout_hz``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import MessageError, ParameterError
from flexbeam_sim.model import ArmBeamModel

FloatArray = NDArray[np.float64]
_ZERO3 = np.zeros(3)


class BeamEstimate(Protocol):
    """What the controller reads from an estimate (``flexbeam_observer.estimate.Estimate``)."""

    @property
    def t(self) -> float:
        """Sample time [s]."""

    @property
    def q(self) -> FloatArray:
        """Modal coordinates q̂ [m], shape (N,)."""

    @property
    def dq(self) -> FloatArray:
        """Modal rates q̂̇ [m/s], shape (N,)."""

    @property
    def joint_load(self) -> FloatArray:
        """F̂ [N m], shape (3,)."""


def lowpass_gain(cutoff_hz: float, rate_hz: float) -> float:
    """1 − e^{−2π f T}, f = ``cutoff_hz``, 1/T = ``rate_hz``: step gain of ẏ = 2π f (u − y)."""
    period = 1.0 / rate_hz
    return 1.0 - float(np.exp(-2.0 * np.pi * cutoff_hz * period))


def design_beam_gain(model: ArmBeamModel, params: Mapping[str, Any]) -> FloatArray:
    """K_b, shape (3, 2N), of τ_b = −K_b [q̂; q̂̇] from the ``controller.damping.*`` parameters.

    ``position_gains`` [N m/m], ``velocity_gains`` [N m s/m]: 3 M values each for the M modes,
    K_b[i, j] = position_gains[3 j + i], K_b[i, N + j] = velocity_gains[3 j + i]. ParameterError
    if M > N (the design model's) or a list does not hold 3 M values.
    """
    n = model.n_modes
    modes = int(params['controller.damping.modes'])
    if modes > n:
        # The design model is the observer's (observer.beam.modes, by default beam.modes).
        msg = (f'parameter controller.damping.modes: at most observer.beam.modes = {n}, '
               f'got {modes}')
        raise ParameterError(msg)
    gain = np.zeros((3, 2 * n))
    for name, offset in (('position_gains', 0), ('velocity_gains', n)):
        values = np.asarray(params[f'controller.damping.{name}'], dtype=np.float64)
        if values.shape != (3 * modes,):
            msg = (f'parameter controller.damping.{name}: {3 * modes} values for '
                   f'controller.damping.modes = {modes}, got {values.size}')
            raise ParameterError(msg)
        gain[:, offset:offset + modes] = values.reshape(modes, 3).T
    return gain


class Controller:
    """Eq. 51 with torque saturation, optional matched gravity and optional beam damping.

    ``model`` is the design model, the observer's: the only model it may know. ``params``: the
    ``controller.*`` parameters and ``sim.rate_hz`` 1/T [Hz], the rate :meth:`torque` is called at.
    ``saturation_count``, ``nonfinite_count``: calls of :meth:`torque` that clamped, or whose law
    was not finite (PD + G used); ``beam_gain``: K_b (3, 2N), None for ``variant: paper``.
    """

    def __init__(self, model: ArmBeamModel, params: Mapping[str, Any]) -> None:
        self.model = model
        self.theta_d = np.asarray(params['controller.target_positions'], dtype=np.float64)
        self.k1 = np.asarray(params['controller.k1'], dtype=np.float64)
        self.k2 = np.asarray(params['controller.k2'], dtype=np.float64)
        self.k3 = np.asarray(params['controller.k3'], dtype=np.float64)
        self.limits = np.asarray(params['controller.torque_limits'], dtype=np.float64)
        self._lower = -self.limits
        self.k3_form = str(params['controller.k3_form'])
        self.gravity = str(params['controller.gravity'])
        self.variant = str(params['controller.variant'])
        self.timeout = float(params['controller.timeout'])
        rate = float(params['sim.rate_hz'])
        # 0 = raw F̂ (the paper's law).
        self.k3_filter_gain = lowpass_gain(float(params['controller.k3_filter_hz']), rate)
        self._filtered_load: FloatArray | None = None
        # With a static load to remove, the filter runs on F̂ − F_static and starts at rest.
        self._filter_starts_at_rest = (self.gravity == 'matched'
                                       and bool(model.params.beam_weight))
        self._filtered_time: float | None = None
        self.beam_gain: FloatArray | None = None
        # Washout of τ_b: 1 − a of w_{k+1} = a w_k + (1 − a) τ_b,k, and 2π f_w [1/s].
        washout = float(params['controller.damping.washout_hz'])
        self.washout_rate = 2.0 * np.pi * washout
        self.washout_gain = lowpass_gain(washout, rate)
        self._washout_state = np.zeros(3)
        self._washout_time: float | None = None
        if self.variant == 'damping':
            self.beam_gain = design_beam_gain(model, params)
        self.saturation_count = 0
        self.nonfinite_count = 0
        self._static_key: bytes | None = None
        self._static_q = np.zeros(model.n_modes)
        # Right-hand sides [I; 0] of the unit torques (load_sensitivity).
        self._unit_torques = np.zeros((model.n_dof, 3))
        self._unit_torques[:3] = np.eye(3)

    def gravity_torque(self, theta: FloatArray) -> FloatArray:
        """G(θ) [N m] (A19-A21), + ∂U_weight/∂θ at the static sag q_static(θ) if matched."""
        g = self.model.G(theta)
        if self.gravity == 'matched':
            g = g + self.model.beam_weight_torque(theta, self.static_deflection(theta))
        return g

    def static_deflection(self, theta: FloatArray) -> FloatArray:
        """q_static(θ) [m] under the beam's weight (0 if weightless); kept for an equal θ."""
        key = np.asarray(theta, dtype=np.float64).tobytes()
        if key != self._static_key:
            m = self.model
            self._static_q = (m.locked_static_deflection(theta) if m.params.beam_weight
                              else np.zeros(m.n_modes))
            self._static_key = key
        return self._static_q

    def static_joint_load(self, theta: FloatArray) -> FloatArray:
        """F_static(θ) [N m]: the joint load of the beam hanging at rest at θ (0 if weightless)."""
        m = self.model
        if not m.params.beam_weight:
            return np.zeros(3)
        x = m.state(theta, self.static_deflection(theta))
        moment, shear = m.root_loads(x, _ZERO3, np.zeros(m.n_modes))
        return m.F(theta, moment / m.EI, shear / m.EI)

    def load_sensitivity(self, theta: FloatArray, q: FloatArray) -> FloatArray:
        """J = ∂F̂/∂τ (3, 3), exact: ∂ẍ/∂τ = M(x)⁻¹ [I; 0] at θ, q̂ at rest, through A16-A18."""
        m = self.model
        x = m.state(theta, q)
        acc = np.linalg.solve(m.mass_matrix(theta, q), self._unit_torques).astype(np.float64)
        base_moment, base_shear = m.root_loads(x, _ZERO3, np.zeros(m.n_modes))
        loads = np.empty((2, 3))
        for j in range(3):
            moment, shear = m.root_loads(x, acc[:3, j], acc[3:, j])
            loads[0, j] = moment - base_moment
            loads[1, j] = shear - base_shear
        # F(θ, u2, u3) is linear in the root curvature u2 and its slope u3: two columns.
        load_map = np.stack((m.F(theta, 1.0, 0.0), m.F(theta, 0.0, 1.0)), axis=1) / m.EI
        result: FloatArray = load_map @ loads
        return result

    def law(self, theta: FloatArray, dtheta: FloatArray, q: FloatArray, dq: FloatArray,
            joint_load: FloatArray, load_sensitivity: FloatArray | None = None) -> FloatArray:
        """Return the unsaturated τ [N m] of eq. 51 (+ τ_b) for measured θ, θ̇ and q̂, q̂̇, F̂.

        Stateless (no washout, no k3 filter: what design.poles differentiates). With
        ``load_sensitivity`` J, ``joint_load`` is F̂ at τ = 0 and the k3 loop is solved. The
        result may be beyond the limits or non-finite.
        """
        return self._law_dynamic(theta, dtheta, self.dynamic_joint_load(theta, joint_load),
                                 load_sensitivity, self.beam_torque(theta, q, dq))

    def dynamic_joint_load(self, theta: FloatArray, joint_load: FloatArray) -> FloatArray:
        """Return the part of F̂ [N m] the k3 term acts on: F̂ − F_static(θ) if matched, or F̂."""
        if self.gravity == 'matched':
            result: FloatArray = joint_load - self.static_joint_load(theta)
            return result
        return joint_load

    def beam_deviation(self, theta: FloatArray, q: FloatArray) -> FloatArray:
        """Return q̂ − q_static(θ) [m], what the damping term acts on (q̂ if weightless)."""
        if self.model.params.beam_weight:
            result: FloatArray = q - self.static_deflection(theta)
            return result
        return q

    def beam_torque(self, theta: FloatArray, q: FloatArray, dq: FloatArray) -> FloatArray:
        """τ_b = −K_b [q̂ − q_static(θ); q̂̇] [N m] before the washout; zero for variant paper."""
        if self.beam_gain is None:
            return _ZERO3
        result: FloatArray = -(self.beam_gain @ np.concatenate(
            (self.beam_deviation(theta, q), dq)))
        return result

    @property
    def washout_state(self) -> FloatArray:
        """W [N m], shape (3,): the low-passed τ_b the washout subtracts next period."""
        return self._washout_state

    def washout(self, beam_torque: FloatArray, t: float) -> FloatArray:
        """One period of the washout: τ_b − w_k [N m], then w_{k+1} = a w_k + (1 − a) τ_b.

        ``t``: the estimate's time [s] (going back resets w); a non-finite τ_b passes unchanged.
        """
        if self.washout_gain == 0.0 or not np.isfinite(beam_torque).all():
            return beam_torque
        if self._washout_time is not None and t < self._washout_time:
            self._washout_state = np.zeros(3)
        self._washout_time = t
        result: FloatArray = beam_torque - self._washout_state
        self._washout_state = self._washout_state + self.washout_gain * (
            beam_torque - self._washout_state)
        return result

    def _law_dynamic(self, theta: FloatArray, dtheta: FloatArray, load: FloatArray,
                     load_sensitivity: FloatArray | None,
                     beam_torque: FloatArray) -> FloatArray:
        # Eq. 51 + τ_b with the k3 term's load already the dynamic part (see law).
        e = theta - self.theta_d
        tau = self.gravity_torque(theta) - self.k1 * e - self.k2 * dtheta + beam_torque
        w = self.k3 * dtheta
        if load_sensitivity is not None:
            # F̂ = a' − J (w ∘ g(F̂)) with a' the load under the k3-free torque.
            load = _solve_k3_loop(load + load_sensitivity @ tau, load_sensitivity, w,
                                  self.k3_form)
        if self.k3_form == 'norm':
            return tau - float(load @ load) * w
        return tau - w * load**2

    def torque(self, estimate: BeamEstimate, theta: FloatArray, dtheta: FloatArray,
               t: float | None = None,
               estimate_torque: FloatArray | None = None) -> FloatArray:
        """Torque command τ [N m] for the measured θ [rad], θ̇ [rad/s] and the observer's estimate.

        Finite and within ±``controller.torque_limits``. With the current time ``t`` [s], an
        estimate older than ``controller.timeout`` gives PD + G (the watchdog); with the torque
        ``estimate_torque`` [N m] F̂ was computed with, the k3 loop is solved. A non-finite θ gives
        zero torque, a non-finite estimate PD + G; MessageError for a wrong shape, before any
        state changes.
        """
        theta, dtheta = self._checked(estimate, theta, dtheta, estimate_torque)
        # Stale unless provably fresh: a NaN t̂ (or t) is never fresh.
        stale = (not np.isfinite(estimate.t)
                 or (t is not None and not t - estimate.t <= self.timeout))
        if not np.isfinite(theta).all():
            # No torque law is defined without a finite angle (G(θ) itself is not).
            self.nonfinite_count += 1
            tau = np.zeros(3)
        elif stale:
            tau = self._pd_gravity(theta, dtheta)
        elif self.k3_filter_gain > 0.0:
            # The filter runs on the dynamic part: filtering F̂ and subtracting F_static(θ)
            # afterwards leaves the lag of F̄ behind a pose-dependent static load in the gain.
            dynamic = self.dynamic_joint_load(
                theta, np.asarray(estimate.joint_load, dtype=np.float64))
            tau = self._law_dynamic(theta, dtheta, self.filter_load(dynamic, estimate.t), None,
                                    self._washed_beam_torque(theta, estimate))
        elif estimate_torque is None:
            tau = self._law_dynamic(theta, dtheta,
                                    self.dynamic_joint_load(theta, estimate.joint_load), None,
                                    self._washed_beam_torque(theta, estimate))
        else:
            sens = self.load_sensitivity(theta, estimate.q)
            free_load = estimate.joint_load - sens @ np.asarray(estimate_torque, dtype=np.float64)
            tau = self._law_dynamic(theta, dtheta, self.dynamic_joint_load(theta, free_load),
                                    sens, self._washed_beam_torque(theta, estimate))
        if not np.isfinite(tau).all():
            # A diverged estimate must not reach the actuators: fall back to the terms that
            # need no estimate, and to zero torque if even the measurement is not finite.
            self.nonfinite_count += 1
            tau = self._pd_gravity(theta, dtheta)
            if not np.isfinite(tau).all():
                tau = np.zeros(3)
        # minimum/maximum: np.clip's dispatch costs more than the clamp itself (3 values).
        clamped: FloatArray = np.minimum(np.maximum(tau, self._lower), self.limits)
        if (clamped != tau).any():
            self.saturation_count += 1
        return clamped

    def _checked(self, estimate: BeamEstimate, theta: Any, dtheta: Any,
                 estimate_torque: Any) -> tuple[FloatArray, FloatArray]:
        # The shapes `torque` needs, as float64 θ, θ̇: a wrong one would be stored in the k3
        # filter or the washout and make every later call fail.
        n = self.model.n_modes
        theta = np.asarray(theta, dtype=np.float64)
        dtheta = np.asarray(dtheta, dtype=np.float64)
        for name, value, size in (('theta', theta, 3), ('dtheta', dtheta, 3),
                                  ('estimate.joint_load', estimate.joint_load, 3),
                                  ('estimate.q', estimate.q, n), ('estimate.dq', estimate.dq, n),
                                  ('estimate_torque', estimate_torque, 3)):
            if name == 'estimate_torque' and value is None:
                continue
            if np.shape(value) != (size,):
                msg = (f'Controller.torque: {name} must hold {size} values, got shape '
                       f'{np.shape(value)}')
                raise MessageError(msg)
        return theta, dtheta

    def filter_load(self, joint_load: FloatArray, t: float) -> FloatArray:
        """Run one period of the k3 filter, F̄_k = F̄_{k−1} + (1 − e^{−2π f_c T})(F̂_k − F̄_{k−1}).

        ``t``: the estimate's time [s] (earlier than the last: the filter starts again). It
        starts at F̂_k, or from F̄ = 0 for the dynamic part (``gravity: matched``, weighted model).
        A non-finite F̂ is returned as it is and leaves the filter alone.
        """
        if not np.isfinite(joint_load).all():
            return joint_load
        restarted = self._filtered_time is not None and t < self._filtered_time
        self._filtered_time = t
        if (self._filtered_load is None or restarted) and self._filter_starts_at_rest:
            # The dynamic part starts from its rest value, 0: the first sample of a beam
            # released from its undeformed shape is −F_static, a transient, not a mean load.
            self._filtered_load = self.k3_filter_gain * joint_load
        elif self._filtered_load is None or restarted:
            self._filtered_load = joint_load.copy()
        else:
            self._filtered_load = self._filtered_load + self.k3_filter_gain * (
                joint_load - self._filtered_load)
        return self._filtered_load

    def _washed_beam_torque(self, theta: FloatArray, estimate: BeamEstimate) -> FloatArray:
        if self.beam_gain is None:
            return _ZERO3
        return self.washout(self.beam_torque(theta, estimate.q, estimate.dq), estimate.t)

    def _pd_gravity(self, theta: FloatArray, dtheta: FloatArray) -> FloatArray:
        result: FloatArray = (self.gravity_torque(theta) - self.k1 * (theta - self.theta_d)
                              - self.k2 * dtheta)
        return result


def _solve_k3_loop(load0: FloatArray, sens: FloatArray, w: FloatArray, form: str) -> FloatArray:
    # Solve F = load0 − J (w ∘ g(F)), g = ‖F‖² 1 (norm) or F ∘ F (componentwise).
    if form == 'norm':
        v = sens @ w
        vv = float(v @ v)
        aa = float(load0 @ load0)
        b = 1.0 + 2.0 * float(load0 @ v)
        disc = b * b - 4.0 * vv * aa
        if vv == 0.0:
            return load0
        # Smaller root in the cancellation-free form; without a real root (weak loops only
        # are solvable, model notes 7) take the s closest to one, the parabola's vertex.
        s = 2.0 * aa / (b + np.sqrt(disc)) if disc >= 0.0 and b > 0.0 else max(b, 0.0) / (2 * vv)
        result: FloatArray = load0 - s * v
        return result
    load = load0.copy()
    for _ in range(20):
        residual = load - load0 + sens @ (w * load**2)
        step = np.linalg.solve(np.eye(3) + 2.0 * sens * (w * load)[None, :], residual)
        load = load - step
        if np.max(np.abs(step)) <= 1e-12 * (1.0 + np.max(np.abs(load))):
            break
    return load

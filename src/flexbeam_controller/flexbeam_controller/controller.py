r"""The observer-based independent joint controller of eq. 51, and its `damping` variant.

.. math::

    τ = −k_1 e − k_2 \dot e − k_3 \dot e\, ‖\hat F‖² + G(θ) \;[+ τ_b],
    \qquad e = θ − θ_d,\; \dot e = \dot θ

with F̂ = F(θ, û''(0), û'''(0)) from the observer (A16-A18, by force summation; model notes 7).
The paper leaves e undefined; e = θ − θd is the only reading consistent with eqs. 54-57, and
ė is the measured θ̇ (θd is constant). The k3 term is read as the scalar ‖F̂‖² times k3 ė
(eq. 51, ``controller.k3_form: norm``); the proof terms N1-N3 use F̂_i² k3_i ė_i instead
(``componentwise``). τ_b is the beam-damping term of ``controller.variant: damping``, its gain
K_b from the parameters (:func:`design_beam_gain`; designed offline by
:mod:`flexbeam_controller.design.beam_gains`).

The algebraic loop of the k3 term (model notes 7): F̂ comes from the observer's accelerations,
which depend on the torque, which depends on F̂. The estimate is computed with the torque held
over the interval ending at its sample time; fed back as it is, a sampled loop iterates
F̂_k = F̂(τ_{k−1}) with a loop gain 2 k3 |θ̇| ‖F̂‖ ‖∂F̂/∂τ‖ that exceeds 1 in the paper's
transient (k3 = 10), and the torque chatters and diverges. Given the torque the estimate was
computed with, :meth:`Controller.torque` removes it: F̂ is affine in τ, F̂(τ) = F̂_est +
J (τ − τ_est) with J = ∂F̂/∂τ from the design model's mass blocks, and eq. 51 is solved for the
consistent pair (τ, F̂) at the sample: in closed form for the norm form (the smaller root of
|v|² s² − (1 + 2a'·v) s + |a'|² = 0, s = ‖F̂‖²) and by Newton's method componentwise.

``controller.k3_filter_hz`` > 0 (a discretisation choice beyond the paper, docs/controller.md):
the F̂ in the k3 term is first passed through a first-order low-pass at that cutoff f_c,
discretised exactly at ``sim.rate_hz`` (F̄_k = F̄_{k−1} + (1 − e^{−2π f_c T}) (F̂_k − F̄_{k−1}),
started at the first F̂). Raw, ‖F̂‖² carries the aliased high-mode content of the force
summation, and at 1 kHz with one period of delay Table 2's k3 = 10 diverges for N ≥ 3; the
filtered gain varies slowly. The algebraic loop is then not solved: the current F̂ enters with
weight 1 − e^{−2π f_c T} ≪ 1.

``controller.gravity: matched`` adds the beam's weight to G (A19-A21 leave it out, model
notes 4.1/12): the model's ``beam_weight_torque`` at the locked static sag, G_beam(θ) of the
undeformed beam plus the sag's own weight moment. It lets k3 act on the dynamic part of F̂
only: F̂ minus the static root load of the beam hanging under its weight at the current pose,
since at rest F̂ equals that
static load and the k3 term would otherwise add damping that never vanishes. With the k3
filter it is this dynamic part that is filtered and, on a weighted design model, started from
its rest value 0, not from the first sample: the beam starts undeformed, so the first
F̂ − F_static is ≈ −F_static, a release transient (≈ 5 N m on the physical preset,
k3 ‖·‖² ≈ 260 N m s/rad, beyond what one period of delay tolerates).
With a weighted design model the damping term likewise acts on the beam's motion about its
sag, τ_b = −K_b [q̂ − q_static(θ); q̂̇] with q_static the locked static deflection.

``controller.damping.washout_hz`` f_w > 0: τ_b passes a first-order high-pass (washout)
before it is added, τ_b,hp = τ_b − w, ẇ = 2π f_w (τ_b − w), discretised exactly for a τ_b
held over each period (w_{k+1} = a w_k + (1 − a) τ_b,k, a = e^{−2π f_w T}; w starts at 0 and
again when the estimate's time jumps back). The damping acts at the beam's frequencies
(≥ 25 rad/s against 2π f_w ≈ 2 rad/s) and leaves the slow rigid motion, which sets the
joint tracking's settling, to PD + G: the beam's slow quasi-static deflection and the
observer's slow error no longer reach the joints (docs/controller.md).

References
----------
.. [1] Dynamic modeling and infinite-dimensional observer-based control for manipulation of
   flexible beam by a multi-link robot, Complex & Intelligent Systems 9:3249-3260 (2023).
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


def _vector(params: Mapping[str, Any], name: str) -> FloatArray:
    value = np.asarray(params[name], dtype=np.float64)
    if value.shape != (3,) or not np.isfinite(value).all():
        msg = f'parameter {name}: expected 3 finite numbers, got {params[name]!r}'
        raise ValueError(msg)
    return value


def lowpass_gain(cutoff_hz: float, rate_hz: float) -> float:
    """
    1 − e^{−2π f T}: the step gain of a first-order low-pass discretised exactly at 1/T.

    ẏ = 2π f (u − y) with u held over each period gives y_{k+1} = y_k + (1 − e^{−2π f T})
    (u_k − y_k): the k3 filter (f = ``controller.k3_filter_hz``) and the washout's low-passed
    state (f = ``controller.damping.washout_hz``).

    Parameters
    ----------
    cutoff_hz : float
        f [Hz]; 0 gives 0 (no filter).
    rate_hz : float
        1/T, ``sim.rate_hz`` [Hz].

    Returns
    -------
    float
        [1], in [0, 1).
    """
    period = 1.0 / rate_hz
    return 1.0 - float(np.exp(-2.0 * np.pi * cutoff_hz * period))


def design_beam_gain(model: ArmBeamModel, params: Mapping[str, Any]) -> FloatArray:
    """
    K_b of the damping term τ_b = −K_b [q̂; q̂̇]: the gains on modes 1 … M from the parameters.

    ``controller.damping.modes`` M; ``position_gains`` [N m/m] and ``velocity_gains``
    [N m s/m] hold 3 M values each, mode by mode (mode 1 on joints 1-3, then mode 2, …):
    K_b[i, j] = position_gains[3 j + i], K_b[i, N + j] = velocity_gains[3 j + i].

    Parameters
    ----------
    model : ArmBeamModel
        The design model (sets N ≥ M).
    params : Mapping[str, Any]
        ``controller.damping.modes``, ``position_gains`` and ``velocity_gains``.

    Returns
    -------
    numpy.ndarray
        K_b, shape (3, 2N).

    Raises
    ------
    flexbeam_msgs_py.errors.ParameterError
        If M exceeds N or a gain list does not hold 3 M values.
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
    """
    Eq. 51 with torque saturation, optional matched gravity and optional beam damping.

    Parameters
    ----------
    model : ArmBeamModel
        The controller's design model: the observer's (``ModelParams.from_parameters(params,
        'observer')``), the only model the controller may know.
    params : Mapping[str, Any]
        ``controller.*`` parameters: ``target_positions`` θd [rad], ``k1`` [N m/rad], ``k2``
        [N m s/rad], ``k3`` [s/(N m rad)], ``k3_form``, ``torque_limits`` τ_max [N m],
        ``gravity``, ``variant``, ``timeout`` [s] and, for the damping variant,
        ``controller.damping.*``; ``sim.rate_hz`` 1/T [Hz], the rate :meth:`torque` is called
        at (the k3 filter is discretised at it).

    Attributes
    ----------
    saturation_count : int
        Calls of :meth:`torque` in which at least one joint torque was clamped.
    nonfinite_count : int
        Calls in which the law gave a non-finite torque (then PD + G alone was used).
    beam_gain : numpy.ndarray or None
        K_b of the damping term τ_b = −K_b [q̂ − q_static(θ); q̂̇], shape (3, 2N); None for
        ``paper``.
    """

    def __init__(self, model: ArmBeamModel, params: Mapping[str, Any]) -> None:
        self.model = model
        self.theta_d = _vector(params, 'controller.target_positions')
        self.k1 = _vector(params, 'controller.k1')
        self.k2 = _vector(params, 'controller.k2')
        self.k3 = _vector(params, 'controller.k3')
        self.limits = _vector(params, 'controller.torque_limits')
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
        if self.k3_form not in ('norm', 'componentwise'):
            msg = f'parameter controller.k3_form: norm or componentwise, got {self.k3_form!r}'
            raise ValueError(msg)
        if self.gravity not in ('paper', 'matched'):
            msg = f'parameter controller.gravity: paper or matched, got {self.gravity!r}'
            raise ValueError(msg)
        if self.variant not in ('paper', 'damping'):
            msg = f'parameter controller.variant: paper or damping, got {self.variant!r}'
            raise ValueError(msg)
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
        """
        Gravity compensation: G(θ) (A19-A21), plus the beam's weight with ``gravity: matched``.

        The beam's part is ``beam_weight_torque(θ, q_static(θ))`` = ∂U_weight/∂θ at the
        locked static sag: G_beam(θ) of the undeformed beam − g sin φ (p·q_static) [− ½ g
        cos φ q_staticᵀH0 q_static with stiffening] (model notes 4.1). At rest at θd in the
        sag this is exactly what holds the arm still; G_beam alone left ≈ 0.025 N m per joint
        unbalanced on the physical preset (a 2.5·10⁻³ rad steady error). A weightless design
        model has no sag (q_static = 0), and the term reduces to G_beam(θ).

        Parameters
        ----------
        theta : numpy.ndarray
            Measured θ [rad], shape (3,).

        Returns
        -------
        numpy.ndarray
            [N m], shape (3,).
        """
        g = self.model.G(theta)
        if self.gravity == 'matched':
            g = g + self.model.beam_weight_torque(theta, self.static_deflection(theta))
        return g

    def static_deflection(self, theta: FloatArray) -> FloatArray:
        """
        q_static(θ): the locked static deflection under the beam's weight, 0 if weightless.

        Several terms of one period need it at the same measured θ (gravity, F_static, the
        damping term's q̂ − q_static), so the last result is kept and reused for an equal θ.

        Parameters
        ----------
        theta : numpy.ndarray
            θ [rad], shape (3,).

        Returns
        -------
        numpy.ndarray
            q_static [m], shape (N,) (do not modify: it may be returned again).
        """
        key = np.asarray(theta, dtype=np.float64).tobytes()
        if key != self._static_key:
            m = self.model
            self._static_q = (m.locked_static_deflection(theta) if m.params.beam_weight
                              else np.zeros(m.n_modes))
            self._static_key = key
        return self._static_q

    def static_joint_load(self, theta: FloatArray) -> FloatArray:
        """
        F at rest: the joint load of the beam hanging under its weight at pose θ.

        Force summation (``ArmBeamModel.root_loads``) with zero velocities and accelerations
        and the locked static deflection; zero for a weightless design model (no weight in
        the root loads).

        Parameters
        ----------
        theta : numpy.ndarray
            θ [rad], shape (3,).

        Returns
        -------
        numpy.ndarray
            F_static [N m], shape (3,).
        """
        m = self.model
        if not m.params.beam_weight:
            return np.zeros(3)
        x = m.state(theta, self.static_deflection(theta))
        moment, shear = m.root_loads(x, _ZERO3, np.zeros(m.n_modes))
        return m.F(theta, moment / m.EI, shear / m.EI)

    def load_sensitivity(self, theta: FloatArray, q: FloatArray) -> FloatArray:
        """
        J = ∂F̂/∂τ: how the force-summation joint load responds to the joint torque.

        The accelerations are affine in τ (M(x) ẍ = r + [τ; 0]), so ∂ẍ/∂τ = M(x)⁻¹ [I; 0]:
        one solve with the three unit torques as right-hand sides. The root loads are affine
        in the accelerations and F (A16-A18) linear in them, so J follows exactly from the
        root loads of those three columns minus the acceleration-free part (no difference
        step). Evaluated at rest (θ̇ = q̇ = 0): the velocity terms do not depend on τ.

        Parameters
        ----------
        theta : numpy.ndarray
            θ where the coefficients are evaluated (the measured θ) [rad], shape (3,).
        q : numpy.ndarray
            Modal coordinates [m] (the mass matrix depends on q only with the extra terms).

        Returns
        -------
        numpy.ndarray
            J [1], shape (3, 3).
        """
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
        """
        Unsaturated torque of eq. 51 (+ τ_b) for given measurement and beam estimate.

        Stateless: τ_b enters before the washout and the k3 filter is not applied (the
        linearisation of :mod:`flexbeam_controller.design.poles` differentiates this and adds
        the washout's own state).

        Parameters
        ----------
        theta, dtheta : numpy.ndarray
            Measured θ [rad] and θ̇ = ė [rad/s], shape (3,).
        q, dq : numpy.ndarray
            Beam estimate q̂ [m], q̂̇ [m/s], shape (N,) (used by the damping term only).
        joint_load : numpy.ndarray
            F̂ [N m], shape (3,): at τ = 0 if ``load_sensitivity`` is given (then the loop of
            the k3 term is solved), else as estimated.
        load_sensitivity : numpy.ndarray, optional
            J = ∂F̂/∂τ, shape (3, 3) (:meth:`load_sensitivity`).

        Returns
        -------
        numpy.ndarray
            τ [N m], shape (3,), possibly beyond the limits or non-finite.
        """
        return self._law_dynamic(theta, dtheta, self.dynamic_joint_load(theta, joint_load),
                                 load_sensitivity, self.beam_torque(theta, q, dq))

    def dynamic_joint_load(self, theta: FloatArray, joint_load: FloatArray) -> FloatArray:
        """
        Return the part of F̂ the k3 term acts on: F̂ − F_static(θ) (``gravity: matched``) or F̂.

        Parameters
        ----------
        theta : numpy.ndarray
            Measured θ [rad], shape (3,).
        joint_load : numpy.ndarray
            F̂ [N m], shape (3,).

        Returns
        -------
        numpy.ndarray
            [N m], shape (3,).
        """
        if self.gravity == 'matched':
            result: FloatArray = joint_load - self.static_joint_load(theta)
            return result
        return joint_load

    def beam_deviation(self, theta: FloatArray, q: FloatArray) -> FloatArray:
        """
        Return the part of q̂ the damping term τ_b acts on: q̂ − q_static(θ).

        q_static is the locked static deflection under the beam's weight (the sag q̂ holds at
        rest); a weightless design model has none, and q̂ is returned as it is.

        Parameters
        ----------
        theta : numpy.ndarray
            Measured θ [rad], shape (3,).
        q : numpy.ndarray
            q̂ [m], shape (N,).

        Returns
        -------
        numpy.ndarray
            [m], shape (N,).
        """
        if self.model.params.beam_weight:
            result: FloatArray = q - self.static_deflection(theta)
            return result
        return q

    def beam_torque(self, theta: FloatArray, q: FloatArray, dq: FloatArray) -> FloatArray:
        """
        Return the damping variant's term before the washout, τ_b = −K_b [q̂ − q_s(θ); q̂̇].

        On the beam's motion about its sag: it vanishes at rest, where gravity compensation
        alone holds the hanging beam. Zero for ``variant: paper``.

        Parameters
        ----------
        theta : numpy.ndarray
            Measured θ [rad], shape (3,).
        q, dq : numpy.ndarray
            q̂ [m], q̂̇ [m/s], shape (N,).

        Returns
        -------
        numpy.ndarray
            τ_b [N m], shape (3,).
        """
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
        """
        One period of the washout of τ_b: τ_b − w_k, then w_{k+1} = a w_k + (1 − a) τ_b.

        Parameters
        ----------
        beam_torque : numpy.ndarray
            τ_b,k [N m], shape (3,). A non-finite value is returned as it is and leaves the
            state alone (the torque then falls back to PD + G).
        t : float
            The estimate's time [s]; earlier than the last one: the loop restarted, w = 0.

        Returns
        -------
        numpy.ndarray
            τ_b,hp,k [N m], shape (3,); τ_b itself with ``washout_hz: 0``.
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
        """
        Joint torque command for the measurement (θ, θ̇) and the observer's estimate.

        Parameters
        ----------
        estimate : Estimate
            The observer's estimate (F̂ = ``joint_load``, q̂, q̂̇).
        theta, dtheta : numpy.ndarray
            Measured θ [rad], θ̇ [rad/s], shape (3,).
        t : float, optional
            Current time [s]. If given and the estimate is older than ``controller.timeout``,
            the estimate is not used (PD + G alone, the watchdog of the controller node).
        estimate_torque : numpy.ndarray, optional
            The torque the estimate's accelerations (hence F̂) were computed with [N m]. If
            given, the algebraic loop of the k3 term is solved (module docstring); if not,
            F̂ is used as estimated.

        Returns
        -------
        numpy.ndarray
            τ [N m], shape (3,), finite and within ±``controller.torque_limits``.

        Raises
        ------
        flexbeam_msgs_py.errors.MessageError
            An argument has the wrong shape (θ, θ̇, F̂, τ of the estimate not 3 values, q̂,
            q̂̇ not N): checked before any state changes, so the call leaves the
            controller's filters and counters as they were.

        Notes
        -----
        Non-finite values are not errors: a non-finite θ gives zero torque, a non-finite
        estimate PD + G, and an estimate whose time t̂ is not finite counts as stale.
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
        """
        One period of the k3 filter: F̄_k = F̄_{k−1} + (1 − e^{−2π f_c T}) (F̂_k − F̄_{k−1}).

        Parameters
        ----------
        joint_load : numpy.ndarray
            F̂_k [N m], shape (3,). A non-finite value is returned as it is and leaves the
            filter state alone (the torque then falls back to PD + G).
        t : float
            The estimate's time [s]. An estimate older than the last one filtered means the
            loop restarted (simulation time jumped back): the filter starts again from F̂_k.

        Returns
        -------
        numpy.ndarray
            F̄_k [N m], shape (3,); F̂ itself at the first call and after a restart, or, with
            ``gravity: matched`` on a weighted design model (F̂ is then the dynamic part,
            whose rest value is 0), the step from F̄ = 0.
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

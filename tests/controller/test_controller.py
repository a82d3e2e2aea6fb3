"""Eq. 51 term by term, saturation, matched gravity and the k3 algebraic loop."""

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
import pytest

from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams

from .estimates import FakeEstimate


def make(*overrides: str) -> tuple[ArmBeamModel, Controller]:
    params = load_parameters(None, list(overrides))
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    return model, Controller(model, params)


def estimate(model: ArmBeamModel, load: ArrayLike, t: float = 0.0) -> FakeEstimate:
    zero = np.zeros(model.n_modes)
    return FakeEstimate(t=t, q=zero, dq=zero, joint_load=np.asarray(load, dtype=float))


def test_rest_at_target_gives_gravity_only() -> None:
    # e = 0, ė = 0: eq. 51 reduces to τ = G(θd) (A19-A21), whatever F̂.
    model, ctl = make()
    theta_d = ctl.theta_d
    tau = ctl.torque(estimate(model, [0.3, -0.2, 0.1]), theta_d, np.zeros(3))
    np.testing.assert_allclose(tau, model.G(theta_d), rtol=0, atol=1e-12)


def test_terms_of_eq_51_norm_form() -> None:
    # τ = −k1 e − k2 ė − ‖F̂‖² k3 ė + G, with Table 2's gains, term by term.
    model, ctl = make()
    theta = ctl.theta_d + np.array([0.1, -0.05, 0.02])
    dtheta = np.array([0.3, -0.2, 0.5])
    load = np.array([0.4, -0.3, 0.2])
    k1, k2, k3 = np.array([50, 20, 12.0]), np.array([45, 20, 9.0]), np.array([10, 10, 10.0])
    expected = (-k1 * (theta - ctl.theta_d) - k2 * dtheta - load @ load * k3 * dtheta
                + model.G(theta))
    np.testing.assert_allclose(ctl.torque(estimate(model, load), theta, dtheta), expected,
                               rtol=1e-14, atol=1e-12)


def test_componentwise_form_uses_each_joint_load() -> None:
    model, ctl = make('controller.k3_form:=componentwise', 'controller.k3:=[1.0, 2.0, 3.0]')
    theta = ctl.theta_d
    dtheta = np.array([0.3, -0.2, 0.5])
    load = np.array([0.4, -0.3, 0.2])
    tau = ctl.torque(estimate(model, load), theta, dtheta)
    expected = model.G(theta) - ctl.k2 * dtheta - np.array([1.0, 2.0, 3.0]) * dtheta * load**2
    np.testing.assert_allclose(tau, expected, rtol=1e-14, atol=1e-12)


def test_saturation_is_clamped_and_counted() -> None:
    model, ctl = make('controller.torque_limits:=[5.0, 5.0, 5.0]')
    theta = ctl.theta_d + 1.0
    tau = ctl.torque(estimate(model, np.zeros(3)), theta, np.zeros(3))
    assert np.all(np.abs(tau) <= 5.0)
    assert ctl.saturation_count == 1
    ctl.torque(estimate(model, np.zeros(3)), ctl.theta_d, np.zeros(3))
    assert ctl.saturation_count == 2  # G(θd) itself exceeds 5 N m on joint 1


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_non_finite_estimate_gives_finite_torque(bad: float) -> None:
    model, ctl = make()
    theta = ctl.theta_d + 0.1
    tau = ctl.torque(estimate(model, [bad, 0.0, 0.0]), theta, np.ones(3))
    assert np.all(np.isfinite(tau))
    # The estimate-free terms remain: PD + G.
    expected = model.G(theta) - ctl.k1 * 0.1 - ctl.k2
    np.testing.assert_allclose(tau, expected, rtol=1e-14)
    assert ctl.nonfinite_count == 1
    tau = ctl.torque(estimate(model, np.zeros(3)), np.full(3, np.nan), np.ones(3))
    np.testing.assert_array_equal(tau, np.zeros(3))


def test_stale_estimate_is_ignored() -> None:
    model, ctl = make()
    theta, dtheta = ctl.theta_d + 0.1, np.ones(3)
    old = estimate(model, [5.0, 5.0, 5.0], t=0.0)
    fresh = ctl.torque(old, theta, dtheta, t=0.01)
    stale = ctl.torque(old, theta, dtheta, t=1.0)
    expected = model.G(theta) - ctl.k1 * 0.1 - ctl.k2
    np.testing.assert_allclose(stale, expected, rtol=1e-14)
    assert not np.allclose(fresh, stale)


@pytest.mark.parametrize(('field', 'value'), [
    ('joint_load', np.ones(2)), ('joint_load', np.ones(4)), ('joint_load', np.ones(1)),
    ('q', np.ones(2)), ('dq', np.ones(9)),
])
def test_an_estimate_of_the_wrong_shape_is_refused_and_changes_nothing(field: str,
                                                                       value: Any) -> None:
    # One such call used to be accepted (a 1-value F̂ broadcast, a 2-value one stored in the
    # k3 filter) and then every valid call raised (issue 14, item 9).
    model, ctl = make('controller.variant:=damping')   # q̂, q̂̇ in the law too
    _, twin = make('controller.variant:=damping')      # never sees the bad call
    theta, dtheta = ctl.theta_d + 0.1, np.ones(3)
    bad = dataclasses.replace(estimate(model, [0.4, -0.3, 0.2]), **{field: value})
    with pytest.raises(MessageError, match=f'estimate.{field} must hold'):
        ctl.torque(bad, theta, dtheta, t=0.0)
    for k in range(3):
        good = estimate(model, [0.4, -0.3, 0.2], t=k * 1e-3)
        np.testing.assert_array_equal(ctl.torque(good, theta, dtheta, t=k * 1e-3),
                                      twin.torque(good, theta, dtheta, t=k * 1e-3))
    assert (ctl.saturation_count, ctl.nonfinite_count) == (twin.saturation_count,
                                                           twin.nonfinite_count)


@pytest.mark.parametrize('kwargs', [
    {'theta': np.ones(2)}, {'dtheta': np.ones((3, 1))}, {'estimate_torque': np.zeros(4)},
])
def test_measurements_of_the_wrong_shape_are_refused(kwargs: dict[str, Any]) -> None:
    model, ctl = make()
    args = {'theta': ctl.theta_d, 'dtheta': np.zeros(3), **kwargs}
    with pytest.raises(MessageError, match=f'{next(iter(kwargs))} must hold'):
        ctl.torque(estimate(model, np.zeros(3)), t=0.0, **args)


@pytest.mark.parametrize(('estimate_time', 'now'), [(np.nan, 0.0), (np.nan, None),
                                                    (0.0, np.nan)])
def test_an_estimate_without_a_finite_age_is_stale(estimate_time: float,
                                                   now: float | None) -> None:
    # t − t̂ > timeout is false for NaN: such an estimate never counted as stale.
    model, ctl = make()
    theta, dtheta = ctl.theta_d + 0.1, np.ones(3)
    tau = ctl.torque(estimate(model, [5.0, 5.0, 5.0], t=estimate_time), theta, dtheta, t=now)
    np.testing.assert_allclose(tau, model.G(theta) - ctl.k1 * 0.1 - ctl.k2, rtol=1e-14)


def test_matched_gravity_holds_the_hanging_beam_without_k3_action() -> None:
    # Beam weight on: at rest at θd with the beam's static sag, F̂ equals the static joint
    # load, so the k3 term must vanish and τ = G + the weight's torque at the sag (model notes
    # 4.1, 12 item 4).
    model, ctl = make('model.preset:=physical', 'controller.gravity:=matched')
    theta_d = ctl.theta_d
    static = ctl.static_joint_load(theta_d)
    assert np.linalg.norm(static) > 0.1  # the beam's weight is not negligible
    tau = ctl.torque(estimate(model, static), theta_d, np.array([0.2, 0.1, -0.3]))
    expected = (model.G(theta_d) + model.beam_weight_torque(theta_d)
                - ctl.k2 * np.array([0.2, 0.1, -0.3]))
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)


def test_static_joint_load_is_the_rigid_beam_weight() -> None:
    # At rest the root loads are the weight's: EI u'''(0) = ρK l g cos φ and
    # −EI u''(0) = ½ ρK l² g cos φ (notes 4.1), so F_i = ρK g cos φ (l α̃_i + ½ l²) in the
    # paper's kinematics (no stiffening term without geometric stiffening).
    model, ctl = make('model.beam_weight:=true')
    theta = np.array([0.3, 0.7, -0.4])
    phi = theta.sum()
    expected = model.rho * model.g * np.cos(phi) * (
        model.l * model.alpha_tilde(theta) + 0.5 * model.l**2)
    np.testing.assert_allclose(ctl.static_joint_load(theta), expected, rtol=1e-12)


def test_load_sensitivity_equals_paper_form() -> None:
    # Eq. 11 reads M θ̈ + (...) + F = τ with M the paper's M(θ) (A1-A6), so
    # ∂F/∂τ = I − M ∂θ̈/∂τ = I − M S⁻¹, S the Schur complement of the Lagrangian mass matrix.
    model, ctl = make()
    theta = np.array([2.1, 1.6, 0.3])
    q = np.zeros(model.n_modes)
    full = model.mass_matrix(theta, q)
    schur = full[:3, :3] - full[:3, 3:] @ full[3:, :3] / model.m_q
    expected = np.eye(3) - model.M(theta) @ np.linalg.inv(schur)
    np.testing.assert_allclose(ctl.load_sensitivity(theta, q), expected, atol=1e-12)


def unit_torque_sensitivity(model: ArmBeamModel, theta: np.ndarray,
                            q: np.ndarray) -> np.ndarray:
    # The reference: F̂ at each unit torque through accelerations + root_loads, minus F̂(0).
    x = model.state(theta, q)
    zero, dq = np.zeros(3), np.zeros(model.n_modes)

    def load(tau: np.ndarray) -> np.ndarray:
        ddth, ddq = model.accelerations(theta, q, zero, dq, tau)
        moment, shear = model.root_loads(x, ddth, ddq)
        return np.asarray(model.F(theta, moment / model.EI, shear / model.EI))

    return np.stack([load(unit) - load(zero) for unit in np.eye(3)], axis=1)


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_load_sensitivity_equals_unit_torques_through_the_accelerations(preset: str) -> None:
    # One solve with [I; 0] as right-hand sides gives the same J as four acceleration and
    # root-load evaluations, also with the extra terms (mass matrix depending on q).
    model, ctl = make(f'model.preset:={preset}')
    rng = np.random.default_rng(4)
    for _ in range(5):
        theta = ctl.theta_d + rng.normal(scale=0.4, size=3)
        q = rng.normal(scale=2e-3, size=model.n_modes)
        expected = unit_torque_sensitivity(model, theta, q)
        np.testing.assert_allclose(ctl.load_sensitivity(theta, q), expected,
                                   rtol=0, atol=1e-10 * np.max(np.abs(expected)))


def test_matched_gravity_rest_state_is_the_target() -> None:
    # Physical preset, matched gravity, true states: the loop's rest state is θd itself (the
    # weight's torque at the sag is compensated exactly). With G + G_beam of the undeformed
    # beam, −g sin φ (p·q_static) [− ½ g cos φ q_staticᵀH0 q_static] ≈ 0.025 N m per joint was
    # left over and the arm rested 2.5·10⁻³ rad away (measured 2.51·10⁻³).
    from flexbeam_controller.design.poles import equilibrium

    params = load_parameters(None, ['model.preset:=physical', 'controller.gravity:=matched',
                                    'controller.k3:=[0.0, 0.0, 0.0]'])
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    n = model.n_dof

    class UndeformedBeamWeight(Controller):
        def gravity_torque(self, theta: np.ndarray) -> np.ndarray:
            return np.asarray(self.model.G(theta) + self.model.G_beam(theta))

    errors = []
    for cls in (Controller, UndeformedBeamWeight):
        ctl = cls(model, params)
        x_eq = equilibrium(model, lambda x, c=ctl: c.law(
            x[:3], x[n:n + 3], x[3:n], x[n + 3:], c.static_joint_load(x[:3])), ctl.theta_d)
        errors.append(float(np.linalg.norm(x_eq[:3] - ctl.theta_d)))
    assert errors[0] < 1e-9
    assert errors[1] == pytest.approx(2.5e-3, rel=0.1)


@pytest.mark.parametrize('form', ['norm', 'componentwise'])
def test_k3_loop_is_solved_consistently(form: str) -> None:
    # With the estimate's torque given, τ and F̂(τ) = F̂_est + J (τ − τ_est) satisfy eq. 51
    # simultaneously (model notes 7); a large k3 makes the loop strong.
    model, ctl = make(f'controller.k3_form:={form}', 'controller.k3:=[40.0, 40.0, 40.0]',
                      'controller.k3_filter_hz:=0.0')
    theta = ctl.theta_d + np.array([0.05, -0.02, 0.03])
    dtheta = np.array([0.4, -0.3, 0.6])
    load_est, tau_est = np.array([0.5, 0.4, -0.2]), np.array([-90.0, -35.0, -4.0])
    tau = ctl.torque(estimate(model, load_est), theta, dtheta, estimate_torque=tau_est)
    sens = ctl.load_sensitivity(theta, np.zeros(model.n_modes))
    load = load_est + sens @ (tau - tau_est)
    pd = model.G(theta) - ctl.k1 * (theta - ctl.theta_d) - ctl.k2 * dtheta
    k3_term = (load @ load * ctl.k3 * dtheta if form == 'norm'
               else ctl.k3 * dtheta * load**2)
    np.testing.assert_allclose(tau, pd - k3_term, rtol=0, atol=1e-10)
    # And the loop made a difference: F̂ as estimated gives another torque.
    assert not np.allclose(tau, ctl.torque(estimate(model, load_est), theta, dtheta))


def test_k3_filter_is_the_exact_first_order_step_response() -> None:
    # F̂ = 0 at the first sample, then a unit step: the ZOH-exact low-pass gives
    # F̄_k = 1 − e^{−2π f_c k T} at the samples, and the k3 term uses ‖F̄‖² (eq. 51).
    model, ctl = make('controller.k3_filter_hz:=5.0', 'sim.rate_hz:=1000.0')
    theta = ctl.theta_d + np.array([0.05, -0.02, 0.03])
    dtheta = np.array([0.4, -0.3, 0.6])
    pd = model.G(theta) - ctl.k1 * (theta - ctl.theta_d) - ctl.k2 * dtheta
    ctl.torque(estimate(model, np.zeros(3)), theta, dtheta)
    step = np.array([0.6, -0.8, 0.0])
    for k in range(1, 400):
        tau = ctl.torque(estimate(model, step), theta, dtheta)
        filtered = step * (1.0 - np.exp(-2.0 * np.pi * 5.0 * k / 1000.0))
        np.testing.assert_allclose(tau, pd - filtered @ filtered * ctl.k3 * dtheta,
                                   rtol=0, atol=1e-10)


def test_k3_filter_ignores_a_non_finite_estimate() -> None:
    # A diverged F̂ gives PD + G for that period and does not poison the filter state.
    model, ctl = make('controller.k3_filter_hz:=5.0')
    theta, dtheta = ctl.theta_d + 0.01, np.array([0.2, 0.1, -0.1])
    pd = model.G(theta) - ctl.k1 * (theta - ctl.theta_d) - ctl.k2 * dtheta
    load = np.array([0.3, 0.2, 0.1])
    first = ctl.torque(estimate(model, load), theta, dtheta)
    bad = ctl.torque(estimate(model, np.array([np.nan, 0.0, 0.0])), theta, dtheta)
    np.testing.assert_allclose(bad, pd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ctl.torque(estimate(model, load), theta, dtheta), first,
                               rtol=0, atol=1e-12)


def test_k3_filter_restarts_when_time_jumps_back() -> None:
    # A new run (simulation time reset) must not inherit the previous run's F̄.
    model, ctl = make('controller.k3_filter_hz:=2.0')
    theta, dtheta = ctl.theta_d + 0.01, np.array([0.2, 0.1, -0.1])
    load = np.array([0.3, 0.2, 0.1])
    first = ctl.torque(estimate(model, load, t=0.0), theta, dtheta)
    for k in range(1, 50):
        ctl.torque(estimate(model, np.zeros(3), t=k * 1e-3), theta, dtheta)
    again = ctl.torque(estimate(model, load, t=0.0), theta, dtheta)
    np.testing.assert_allclose(again, first, rtol=0, atol=1e-12)


def test_non_finite_angle_gives_zero_torque() -> None:
    model, ctl = make()
    tau = ctl.torque(estimate(model, np.zeros(3)), np.array([0.0, 0.0, np.inf]), np.zeros(3))
    np.testing.assert_array_equal(tau, np.zeros(3))
    assert ctl.nonfinite_count == 1


def test_damping_term_ignores_the_static_sag() -> None:
    # Weighted design model: at rest at θd the beam hangs at q_static(θd) (≈ 7 mm in mode 1)
    # and F̂ is the static load. τ_b = −K_b [q̂ − q_static(θ); q̂̇] must vanish there, leaving
    # τ = G + beam_weight_torque; on the full q̂ it was a bias of several N m (0.325 rad
    # steady error).
    model, ctl = make('model.preset:=physical', 'controller.gravity:=matched',
                      'controller.variant:=damping', 'controller.k3:=[0.0, 0.0, 0.0]')
    assert ctl.beam_gain is not None
    theta_d = ctl.theta_d
    sag = model.locked_static_deflection(theta_d)
    zero = np.zeros(model.n_modes)
    assert np.linalg.norm(ctl.beam_gain @ np.concatenate((sag, zero))) > 1.0
    rest = FakeEstimate(t=0.0, q=sag, dq=zero, joint_load=ctl.static_joint_load(theta_d))
    tau = ctl.torque(rest, theta_d, np.zeros(3))
    np.testing.assert_allclose(tau, model.G(theta_d) + model.beam_weight_torque(theta_d),
                               rtol=0, atol=1e-12)
    # Off rest the term acts on the beam's motion about the sag, as K_b [δq; q̂̇].
    dq = np.full(model.n_modes, 0.01)
    moving = FakeEstimate(t=1e-3, q=sag + 0.002, dq=dq, joint_load=rest.joint_load)
    expected = (model.G(theta_d) + model.beam_weight_torque(theta_d)
                - ctl.beam_gain @ np.concatenate((np.full(model.n_modes, 0.002), dq)))
    np.testing.assert_allclose(ctl.torque(moving, theta_d, np.zeros(3)), expected, rtol=0,
                               atol=1e-12)


def test_k3_filter_acts_on_the_dynamic_load_only() -> None:
    # Matched gravity, filtered k3: the arm sweeps through poses while F̂ stays the static
    # load of each pose, so the dynamic part is zero at every sample and the k3 term must be
    # too (filtering F̂ and subtracting F_static(θ) afterwards left the filter's lag in it).
    model, ctl = make('model.preset:=physical', 'controller.gravity:=matched')
    dtheta = np.array([0.5, -0.4, 1.0])
    for k in range(200):
        theta = ctl.theta_d + k * 1e-3 * dtheta
        load = ctl.static_joint_load(theta)
        tau = ctl.torque(estimate(model, load, t=k * 1e-3), theta, dtheta)
        expected = (ctl.gravity_torque(theta) - ctl.k1 * (theta - ctl.theta_d)
                    - ctl.k2 * dtheta)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-9)


def test_physical_matched_filtered_k3_settles_without_saturation() -> None:
    # flexbeam sil -p model.preset:=physical -p controller.gravity:=matched (filtered k3):
    # the beam starts undeformed, so F̂ − F_static is ≈ −F_static (≈ 5 N m) at the first
    # sample. Started there, the filter held k3 ‖F̄‖² ≈ 260 N m s/rad on each joint for ~0.3 s,
    # beyond what one period of delay tolerates: 549 saturated periods in 3 s, tip 0.146 m.
    # Started at the dynamic part's rest value 0: none, and the tip swings about its sag only.
    from flexbeam_bringup.sil import ClosedLoop

    params = load_parameters(None, ['model.preset:=physical', 'controller.gravity:=matched'])
    loop = ClosedLoop(params)
    summary = loop.run(1.5)
    assert summary.saturation_count == 0
    sag = abs(loop.design_model.tip_deflection(
        loop.design_model.locked_static_deflection(loop.controller.theta_d)))
    assert summary.max_tip_deflection_m < 2.2 * sag
    assert summary.max_root_shear_n < 10.0


def test_washout_is_the_exact_high_pass_of_a_held_beam_torque() -> None:
    # A constant τ_b (beam held off rest): the washout passes τ_b a^k, a = e^{−2π f_w T},
    # the samples of the continuous high-pass's step response; its state w is the rest.
    model, ctl = make('controller.variant:=damping', 'controller.k3:=[0.0, 0.0, 0.0]',
                      'controller.damping.washout_hz:=0.5', 'sim.rate_hz:=1000.0')
    assert ctl.beam_gain is not None
    a = np.exp(-2.0 * np.pi * 0.5e-3)
    q = np.zeros(model.n_modes)
    q[0] = 1e-3
    est = FakeEstimate(t=0.0, q=q, dq=np.zeros(model.n_modes), joint_load=np.zeros(3))
    tau_b = ctl.beam_torque(ctl.theta_d, q, est.dq)
    for k in range(5):
        step = FakeEstimate(t=k * 1e-3, q=q, dq=est.dq, joint_load=est.joint_load)
        tau = ctl.torque(step, ctl.theta_d, np.zeros(3))
        np.testing.assert_allclose(tau - model.G(ctl.theta_d), a**k * tau_b, rtol=1e-12,
                                   atol=1e-12)
    np.testing.assert_allclose(ctl.washout_state, (1.0 - a**5) * tau_b, rtol=1e-12)
    # A restarted loop (time back to 0) starts the washout at rest again.
    tau = ctl.torque(est, ctl.theta_d, np.zeros(3))
    np.testing.assert_allclose(tau - model.G(ctl.theta_d), tau_b, rtol=1e-12, atol=1e-12)

"""Appendix A terms: M SPD, corrected C, skew-symmetry, eq. (11) form = Lagrangian form.

The printed C of Appendix A is typed in here with its typos (model notes 4.2, 11 #5-7) to show
that it violates Property 1, while the corrected C (the model's) satisfies it.
"""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams

angles = st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3).map(np.array)
rates = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3).map(np.array)

H = 1e-30  # complex step


def appendix_c(model: ArmBeamModel, theta, dtheta, printed: bool) -> np.ndarray:
    """C of (A7)-(A15), typed from the paper; ``printed=False`` applies the corrections."""
    L1, L2, L3 = model.params.link_lengths
    _, L2g, L3g = model.params.com_distances
    _, m2, m3 = model.params.masses
    rho, ell = model.params.linear_density, model.params.beam_length
    d1, d2, d3 = dtheta
    s2, s3, s23 = np.sin(theta[1]), np.sin(theta[2]), np.sin(theta[1] + theta[2])
    c3, c23 = np.cos(theta[2]), np.cos(theta[1] + theta[2])
    w = d1 + d2 + d3
    k = m2 * L2g + m3 * L2
    sp = L3 * ell + 0.5 * ell**2
    lever = L1 * (d2 + d3) * c23 + L2 * d3 * c3
    # Typos: (A8) lacks ρ on the S' term, l on ρL2(θ̇1+θ̇2)c3L1s23 and has L2g for L3g;
    # (A10) lacks L1 on the S' term and has L2g; (A11) has L2g, a + sign and no l.
    rho_a8 = 1.0 if printed else rho
    l_a8 = 1.0 if printed else ell
    lg = L2g if printed else L3g
    l1_a10 = 1.0 if printed else L1
    c11 = (-k * L1 * d2 * s2 - m3 * L1 * L3g * s23 * (d2 + d3) - m3 * L2 * L3g * d3 * s3
           + rho * ell * (L1 * s23 + L2 * s3) * lever)
    c12 = (-k * (d1 + d2) * L1 * s2 - m3 * w * L1 * L3g * s23 - m3 * L2 * lg * d3 * s3
           - rho_a8 * sp * w * L1 * s23 + rho * ell * L2 * s3 * lever
           - rho * l_a8 * L2 * (d1 + d2) * c3 * L1 * s23 + rho * ell * L1 * L2 * d1 * c23 * s3)
    c13 = (-m3 * L1 * L3g * w * s23 - m3 * L2 * L3g * w * s3
           - rho * sp * w * (L1 * s23 + L2 * s3))
    c21 = (k * L1 * d1 * s2 + m3 * L1 * L3g * d1 * s23 - m3 * L2 * lg * d3 * s3
           + rho * sp * w * l1_a10 * s23 + rho * ell * L2 * c3 * (L1 * w * s23 + L2 * d3 * s3)
           - rho * ell * L1 * L2 * d1 * c23 * s3)
    if printed:
        c22 = -(m3 * L2g + rho * L2 * c3) * L2 * d3 * s3
    else:
        c22 = -(m3 * L3g - rho * ell * L2 * c3) * L2 * d3 * s3
    c23_ = -m3 * L2 * L3g * w * s3 - rho * sp * w * L2 * s3
    c31 = (m3 * L1 * L3g * d1 * s23 + m3 * (d1 + d2) * L2 * L3g * s3
           + rho * sp * w * (L1 * s23 + L2 * s3))
    c32 = m3 * L2 * L3g * (d1 + d2) * s3 + rho * sp * w * L2 * s3
    return np.array([[c11, c12, c13], [c21, c22, c23_], [c31, c32, 0.0]])


def m_dot(model: ArmBeamModel, theta, dtheta) -> np.ndarray:
    # dM/dt = Σ ∂M/∂θk θ̇k, exactly by one complex step along θ̇.
    return model.M(theta + 1j * H * dtheta).imag / H


def christoffel_c(model: ArmBeamModel, theta, dtheta) -> np.ndarray:
    dm = [model.M(theta + 1j * H * e).imag / H for e in np.eye(3)]
    c = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            c[i, j] = sum(0.5 * (dm[k][i, j] + dm[j][i, k] - dm[i][k, j]) * dtheta[k]
                          for k in range(3))
    return c


@given(angles)
def test_paper_M_symmetric_positive_definite(theta):
    model = ArmBeamModel(ModelParams(modes=2))
    m = model.M(theta)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-14)
    assert np.linalg.eigvalsh(m).min() > 1e-4
    full = model.mass_matrix(theta, np.zeros(2))
    assert np.linalg.eigvalsh(full).min() > 1e-4


@given(angles, st.floats(-0.05, 0.05))
def test_physical_mass_matrix_spd_for_small_deflection(theta, tip):
    model = ArmBeamModel(ModelParams.preset_params('physical', modes=3))
    q = np.array([tip / 2, -tip / 8, tip / 30])
    full = model.mass_matrix(theta, q)
    np.testing.assert_allclose(full, full.T, rtol=0, atol=1e-14)
    assert np.linalg.eigvalsh(full).min() > 1e-4


def test_model_c_is_the_corrected_appendix_c(paper_model, rng):
    for _ in range(10):
        theta, dtheta = rng.uniform(-3, 3, 3), rng.normal(size=3)
        np.testing.assert_allclose(paper_model.C(theta, dtheta),
                                   appendix_c(paper_model, theta, dtheta, printed=False),
                                   rtol=1e-13, atol=1e-13)


@given(angles, rates, st.floats(-1.0, 1.0))
def test_property_1_skew_with_corrected_c(theta, dtheta, int_udot):
    # Property 1: Ṁ − 2(C + f) skew-symmetric; f = ρ(∫u̇)W is skew on its own.
    model = ArmBeamModel(ModelParams(modes=1))
    dq = np.array([int_udot / model.p[0]])
    n = m_dot(model, theta, dtheta) - 2 * (model.C(theta, dtheta) + model.f(theta, dq))
    np.testing.assert_allclose(n + n.T, 0.0, atol=1e-11 * (1 + np.abs(n).max()))


def test_property_1_fails_with_printed_c(paper_model):
    theta, dtheta = np.array([2.2, 1.7, 0.2]), np.array([0.3, -0.5, 0.8])
    n = m_dot(paper_model, theta, dtheta) - 2 * appendix_c(paper_model, theta, dtheta, True)
    assert np.abs(n + n.T).max() > 0.1


def test_c_differs_from_christoffel_by_gauge_d(paper_model, rng):
    # C = Christoffel(M) + ρ(l α̃·θ̇ + ½l²Σθ̇) W − D, D = ½ρ l L1 L2 sin θ2 [[0,θ̇3,−θ̇2],...]
    # skew with Dθ̇ = 0 (model notes 4.2): same C θ̇, same Property 1.
    m = paper_model
    for _ in range(10):
        theta, dtheta = rng.uniform(-3, 3, 3), rng.normal(size=3)
        v_rig = m.rho * (m.l * m.alpha_tilde(theta) @ dtheta + 0.5 * m.l**2 * dtheta.sum())
        derived = christoffel_c(m, theta, dtheta) + v_rig * m.W(theta)
        d1, d2, d3 = dtheta
        d = 0.5 * m.rho * m.l * m.L1 * m.L2 * np.sin(theta[1]) * np.array(
            [[0, d3, -d2], [-d3, 0, d1], [d2, -d1, 0]])
        np.testing.assert_allclose(m.C(theta, dtheta), derived - d, atol=1e-12)
        np.testing.assert_allclose(d @ dtheta, 0.0, atol=1e-14)


def test_equation_11_form_equals_lagrangian(paper_model, rng, state_of):
    # M θ̈ + (C + f) θ̇ + F(θ, u''(0), u'''(0)) + G = τ with the force-summation root loads.
    m = paper_model
    n = m.n_dof
    for _ in range(5):
        x = state_of(m)
        tau = rng.normal(size=3) * 20
        theta, q, dth, dq = x[:3], x[3:n], x[n:n + 3], x[n + 3:]
        ddth, ddq = m.accelerations(theta, q, dth, dq, tau)
        moment, shear = m.root_loads(x, ddth, ddq)
        lhs = (m.M(theta) @ ddth + (m.C(theta, dth) + m.f(theta, dq)) @ dth
               + m.F(theta, moment / m.EI, shear / m.EI) + m.G(theta))
        np.testing.assert_allclose(lhs, tau, rtol=1e-10, atol=1e-9)
        # The beam equation (12) projected on the modes: M_θqᵀθ̈ + m_q q̈ + (α̃̇·θ̇)p + Kq = 0.
        res = (m.M_thetaq(theta).T @ ddth + m.m_q * ddq
               + (m.alpha_tilde_dot(theta, dth) @ dth) * m.p + m.K * q)
        np.testing.assert_allclose(res, 0.0, atol=1e-9 * np.abs(m.K * q).max())


def test_modal_f_misses_beam_mass(paper_model):
    # Static uniform load (beam weight at rest): modal root shear = exact × Σ(2σj/βj)² (5.3).
    model = ArmBeamModel(ModelParams(beam_weight=True))
    theta = np.array([2.3, 1.8, 0.1])
    q = model.locked_static_deflection(theta)
    x = model.state(theta, q)
    tau = model.G(theta) + model.beam_weight_torque(theta, q)
    ddth, ddq = model.accelerations(theta, q, np.zeros(3), np.zeros(model.n_modes), tau)
    np.testing.assert_allclose(np.abs(np.r_[ddth, ddq]).max(), 0.0, atol=1e-10)
    moment, shear = model.root_loads(x, ddth, ddq)
    cphi = np.cos(theta.sum())
    rho, g, ell = 0.5, 9.81, 1.0
    assert shear == pytest.approx(rho * g * ell * cphi, rel=1e-12)
    assert moment == pytest.approx(-0.5 * rho * g * ell**2 * cphi, rel=1e-12)
    _, shear_modal = model.root_loads_modal(q)
    captured = np.sum((2 * model.modes.sigma / model.modes.beta) ** 2)
    assert shear_modal == pytest.approx(shear * captured, rel=1e-10)
    assert 1 - captured == pytest.approx(0.0506, abs=1e-4)  # 5 % of the mass lost at N = 8


def test_observer_form_of_accelerations(paper_model, rng, state_of):
    # Model notes 6: coefficients at measured (θ, θ̇), velocities of the observer state.
    m = paper_model
    n = m.n_dof
    x, xh = state_of(m), state_of(m)
    theta, dth = x[:3], x[n:n + 3]
    th_h, q_h, dth_h, dq_h = xh[:3], xh[3:n], xh[n:n + 3], xh[n + 3:]
    tau, inj = rng.normal(size=3), rng.normal(size=3)
    ddth, ddq = m.accelerations(th_h, q_h, dth_h, dq_h, tau, theta_c=theta, dtheta_c=dth,
                                joint_force=inj)
    al, ald = m.alpha_tilde(theta), m.alpha_tilde_dot(theta, dth) @ dth_h
    lhs_th = (m.M(theta) + m.M_t(theta)) @ ddth + m.M_thetaq(theta) @ ddq
    rhs_th = (tau - m.G(theta) - m.C(theta, dth) @ dth_h - m.f(theta, dq_h) @ dth
              - ald * (m.m0 * al + m.S1) - inj)
    np.testing.assert_allclose(lhs_th, rhs_th, rtol=1e-11, atol=1e-10)
    lhs_q = m.M_thetaq(theta).T @ ddth + m.m_q * ddq
    np.testing.assert_allclose(lhs_q, -ald * m.p - m.K * q_h, rtol=1e-11, atol=1e-8)
    # With the observer state equal to the plant state it is the plant.
    same = m.accelerations(theta, x[3:n], dth, x[n + 3:], tau, theta_c=theta, dtheta_c=dth)
    plain = m.accelerations(theta, x[3:n], dth, x[n + 3:], tau)
    np.testing.assert_array_equal(np.r_[same], np.r_[plain])


def test_g_beam_is_gradient_of_rigid_beam_weight(rng):
    model = ArmBeamModel(ModelParams(beam_weight=True, modes=2))
    for _ in range(5):
        theta = rng.uniform(-3, 3, 3)
        grad = np.array([model.potential_energy(theta + 1j * H * e, np.zeros(2)).imag / H
                         for e in np.eye(3)])
        np.testing.assert_allclose(grad, model.G(theta) + model.G_beam(theta), rtol=1e-12,
                                   atol=1e-12)


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_schur_solve_equals_full_block_solve(preset, rng, state_of):
    # accelerations() reduces the 3×3 joint block by the modes' share (p·p, p·h, h·h, g terms
    # over m_q); here the full (3+N)×(3+N) system of generalized_forces is solved instead.
    m = ArmBeamModel(ModelParams.preset_params(preset))
    n = m.n_dof
    for _ in range(5):
        x = state_of(m)
        tau = rng.normal(size=3) * 10
        args = (x[:3], x[3:n], x[n:n + 3], x[n + 3:], tau)
        fast = np.r_[m.accelerations(*args)]
        m_tt, m_tq, r_th, r_q = m.generalized_forces(*args)
        full = np.zeros((n, n))
        full[:3, :3], full[:3, 3:], full[3:, :3] = m_tt, m_tq, m_tq.T
        full[3:, 3:] = m.m_q * np.eye(m.n_modes)
        np.testing.assert_allclose(fast, np.linalg.solve(full, np.r_[r_th, r_q]), rtol=1e-10,
                                   atol=1e-10 * np.abs(fast).max())


def test_root_loads_with_observer_coefficients(paper_model, state_of):
    # Observer F̂ (model notes 6-7): coefficients at measured θ, θ̇, velocities the observer's;
    # with the observer state equal to the plant state it is the plant's force summation.
    m = paper_model
    n = m.n_dof
    x, xh = state_of(m), state_of(m)
    tau = np.array([1.0, 2.0, 3.0])
    th, dth = x[:3], x[n:n + 3]
    acc = m.accelerations(xh[:3], xh[3:n], xh[n:n + 3], xh[n + 3:], tau, theta_c=th,
                          dtheta_c=dth)
    moment, shear = m.root_loads(xh, *acc, theta_c=th, dtheta_c=dth)
    al, ald = m.alpha_tilde(th), m.alpha_tilde_dot(th, dth) @ xh[n:n + 3]
    ddth, ddq = acc
    assert shear == pytest.approx(m.m0 * al @ ddth + m.S1 * ddth.sum() + m.m0 * ald
                                  + m.p @ ddq, rel=1e-12)
    assert -moment == pytest.approx(m.S1 * al @ ddth + m.J * ddth.sum() + m.S1 * ald
                                    + m.h @ ddq, rel=1e-12)
    plant_acc = m.accelerations(x[:3], x[3:n], dth, x[n + 3:], tau)
    assert m.root_loads(x, *plant_acc, theta_c=th, dtheta_c=dth) == m.root_loads(x, *plant_acc)

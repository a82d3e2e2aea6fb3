"""The Lagrangian terms: velocity terms by complex step, T and U against the kinematic map.

M(x) ẍ + Ṁẋ − ½∂x(ẋᵀMẋ) + ∂U/∂x + Dq̇ = [τ; 0] (model notes 5.1). The model writes the
velocity terms analytically; here Ṁ and ∂x(ẋᵀMẋ), ∂U/∂x come from complex-step derivatives of
M(x) and U(x), and T, U themselves from quadrature over the beam of the exact position map.
"""

import itertools

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams

H = 1e-30
SWITCHES = list(itertools.product([False, True], repeat=3))


def make(weight: bool, floating: bool, stiffening: bool, zeta: float = 0.0, n: int = 4):
    return ArmBeamModel(ModelParams(modes=n, beam_weight=weight, floating_frame=floating,
                                    geometric_stiffening=stiffening, damping_ratio=zeta))


@pytest.mark.parametrize(('weight', 'floating', 'stiffening'), SWITCHES)
def test_velocity_terms_match_complex_step(weight, floating, stiffening, state_of):
    model = make(weight, floating, stiffening, zeta=0.01)
    n = model.n_dof
    for _ in range(3):
        x = state_of(model, q_scale=0.05, rate=2.0)
        pos, vel = x[:n], x[n:]
        d_m = []
        grad_u = np.empty(n)
        for k in range(n):
            z = pos.astype(complex)
            z[k] += 1j * H
            d_m.append(model.mass_matrix(z[:3], z[3:]).imag / H)
            grad_u[k] = model.potential_energy(z[:3], z[3:]).imag / H
        m_dot = sum(dm * v for dm, v in zip(d_m, vel, strict=True))
        bias = m_dot @ vel - 0.5 * np.array([vel @ dm @ vel for dm in d_m])
        tau = np.array([1.0, -2.0, 3.0])
        m_tt, m_tq, r_th, r_q = model.generalized_forces(pos[:3], pos[3:], vel[:3], vel[3:],
                                                         tau)
        damping = np.r_[np.zeros(3), model.damping * vel[3:]]
        residual = np.r_[r_th, r_q] + bias + grad_u + damping - np.r_[tau, np.zeros(n - 3)]
        scale = np.abs(bias).max() + np.abs(grad_u).max()
        assert np.abs(residual).max() < 1e-12 * scale
        full = model.mass_matrix(pos[:3], pos[3:])
        np.testing.assert_allclose(full[:3, :3], m_tt, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(full[:3, 3:], m_tq, rtol=1e-14, atol=1e-14)


def beam_points(model: ArmBeamModel, pos, stiffening: bool, nodes):
    """Exact position of the beam points R(r) = P3 + (r − s)e3 + u n3 (complex-safe)."""
    th, q = pos[:3], pos[3:]
    phi1, phi2, phi3 = th[0], th[0] + th[1], th[0] + th[1] + th[2]
    L1, L2, L3 = model.params.link_lengths
    ell = model.l
    p3 = (L1 * np.array([np.cos(phi1), np.sin(phi1)]) + L2 * np.array([np.cos(phi2),
                                                                        np.sin(phi2)])
          + L3 * np.array([np.cos(phi3), np.sin(phi3)]))
    e3 = np.array([np.cos(phi3), np.sin(phi3)])
    n3 = np.array([-np.sin(phi3), np.cos(phi3)])
    r = ell * nodes
    u = model.modes.shape(nodes) @ q
    s = np.zeros_like(u)
    if stiffening:
        # s(r) = ½∫0^r u'² dr' by Gauss–Legendre on [0, r] for each node.
        gx, gw = np.polynomial.legendre.leggauss(60)
        for i, ri in enumerate(r):
            xi = 0.5 * (gx + 1) * ri
            du = model.modes.shape(xi / ell, 1) @ q / ell
            s[i] = 0.5 * np.sum(0.5 * ri * gw * du**2)
    pts = p3[:, None] + (r - s)[None, :] * e3[:, None] + u[None, :] * n3[:, None]
    return pts, p3, e3, n3


def link_energy(model: ArmBeamModel, pos, vel):
    def coms(th):
        L1, L2, _ = model.params.link_lengths
        c1, c2, c3 = model.params.com_distances
        a = np.cumsum(th)
        e = [np.array([np.cos(v), np.sin(v)]) for v in a]
        return [c1 * e[0], L1 * e[0] + c2 * e[1], L1 * e[0] + L2 * e[1] + c3 * e[2]]

    th = pos[:3]
    now = coms(th)
    moved = coms(th + 1j * H * vel[:3])
    t = 0.0
    for mi, ii, pm, w in zip(model.params.masses, model.params.inertias, moved,
                             np.cumsum(vel[:3]), strict=True):
        v = pm.imag / H
        t += 0.5 * mi * v @ v + 0.5 * ii * w**2
    u = model.g * sum(mi * p[1] for mi, p in zip(model.params.masses, now, strict=True))
    return t, u


@pytest.mark.parametrize(('floating', 'paper_kinematics'), [(True, False), (False, True)])
def test_energies_match_quadrature_of_kinematic_map(floating, paper_kinematics, state_of):
    model = make(True, floating, False)
    n = model.n_dof
    nodes, weights = model.modes.gauss_legendre()
    for _ in range(3):
        x = state_of(model, q_scale=0.05, rate=2.0)
        pos, vel = x[:n], x[n:]
        pts, _p3, e3, n3 = beam_points(model, pos, False, nodes)
        moved = beam_points(model, pos + 1j * H * vel, False, nodes)
        v = moved[0].imag / H
        if paper_kinematics:
            # Eqs. 15-17: transverse velocity of each point, axial velocity of the clamp.
            v_n = np.einsum('i,ij->j', n3, v)
            a_e = (moved[1].imag / H) @ e3
            t_beam = 0.5 * model.rho * model.l * (weights @ v_n**2 + a_e**2)
        else:
            t_beam = 0.5 * model.rho * model.l * weights @ np.sum(v**2, axis=0)
        u_beam = model.rho * model.g * model.l * weights @ pts[1]
        t_links, u_links = link_energy(model, pos, vel)
        u_strain = 0.5 * model.K @ pos[3:] ** 2
        assert model.kinetic_energy(x) == pytest.approx(t_links + t_beam, rel=1e-12)
        assert model.potential_energy(pos[:3], pos[3:]) == pytest.approx(
            u_links + u_beam + u_strain, rel=1e-12, abs=1e-12)


def test_stiffening_energies_are_second_order_truncation(rng):
    # With foreshortening, T of the model agrees with the exact map up to the dropped terms
    # of third and higher order in (q, q̇): halving q, q̇ divides the error by ≥ 8 (measured:
    # 16, the cubic terms cancel). U is exact: s is exactly quadratic in q.
    model = make(True, True, True, n=3)
    n = model.n_dof
    nodes, weights = model.modes.gauss_legendre()
    base = np.r_[rng.uniform(-3, 3, 3), [0.2, -0.03, 0.01], rng.normal(size=3),
                 [1.0, -0.5, 0.2]]
    errors = []
    for eps in (1.0, 0.5, 0.25):
        x = base.copy()
        x[3:n] *= eps
        x[n + 3:] *= eps
        pos, vel = x[:n], x[n:]
        pts = beam_points(model, pos, True, nodes)[0]
        v = beam_points(model, pos + 1j * H * vel, True, nodes)[0].imag / H
        t_exact = (0.5 * model.rho * model.l * weights @ np.sum(v**2, axis=0)
                   + link_energy(model, pos, vel)[0])
        u_exact = (model.rho * model.g * model.l * weights @ pts[1]
                   + link_energy(model, pos, vel)[1] + 0.5 * model.K @ pos[3:] ** 2)
        errors.append([abs(model.kinetic_energy(x) - t_exact),
                       abs(model.potential_energy(pos[:3], pos[3:]) - u_exact)])
    errors = np.array(errors)
    ratios = errors[:-1, 0] / errors[1:, 0]
    assert np.all(ratios > 7.0), ratios
    assert errors[:, 1].max() < 1e-12

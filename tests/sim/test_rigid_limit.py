"""Rigid limit: a very stiff beam moves the arm like an independent rigid three-link model.

The reference below is written from scratch, by d'Alembert's principle: the beam is a rigid
rod continuing link 3 from the clamp (Gauss–Legendre point masses, exact for the quadratic
kinetic energy), the links are point masses with centroidal inertias. A point at
Σ_i c_i e(φ_i) (φ absolute angles) has velocity J θ̇ with ∂/∂θ_j = Σ_{i≥j} c_i n(φ_i) and the
velocity-product acceleration −Σ_i c_i φ̇_i² e(φ_i); then Σ m Jᵀ(J θ̈ + a_c + g ŷ) + inertias = τ.
Nothing is taken from flexbeam_sim.model.
"""

import numpy as np
from scipy.integrate import solve_ivp

from flexbeam_sim.integrators import integrate_reference
from flexbeam_sim.model import ArmBeamModel, ModelParams

L = (0.7, 0.6, 0.2)
LG = (0.35, 0.35, 0.17)
MASS = (8.0, 8.0, 4.0)
INERTIA = (37e-5, 37e-5, 37e-5)
RHO, ELL, G = 0.5, 1.0, 9.81
ROD = np.polynomial.legendre.leggauss(8)


def _points():
    """(mass, c) with position Σ_i c_i e(φ_i) for the links' COMs and the rod's points."""
    pts = [(MASS[0], (LG[0], 0.0, 0.0)), (MASS[1], (L[0], LG[1], 0.0)),
           (MASS[2], (L[0], L[1], LG[2]))]
    for x, w in zip(*ROD, strict=True):
        r = 0.5 * ELL * (x + 1)
        pts.append((RHO * 0.5 * ELL * w, (L[0], L[1], L[2] + r)))
    return np.array([p[0] for p in pts]), np.array([p[1] for p in pts])


POINT_MASS, POINT_C = _points()
ABS = np.tril(np.ones((3, 3)))  # φ = ABS θ


def rigid_rhs(_t, y):
    theta, dtheta = y[:3], y[3:]
    phi, dphi = ABS @ theta, ABS @ dtheta
    e = np.array([np.cos(phi), np.sin(phi)])      # (2, 3)
    nrm = np.array([-np.sin(phi), np.cos(phi)])
    mass = ABS.T @ np.diag(INERTIA) @ ABS
    force = np.zeros(3)
    for m, c in zip(POINT_MASS, POINT_C, strict=True):
        # Jacobian w.r.t. absolute angles, then chain rule to θ.
        jac = (nrm * c) @ ABS                     # (2, 3)
        acc_c = -(e * c) @ dphi**2                # centripetal part of the acceleration
        mass += m * jac.T @ jac
        force -= m * jac.T @ (acc_c + np.array([0.0, G]))
    return np.r_[dtheta, np.linalg.solve(mass, force)]


def test_stiff_beam_matches_rigid_three_link_model():
    t = np.linspace(0.0, 0.5, 11)
    theta0 = np.array([2.2, 1.7, 0.2])
    rigid = solve_ivp(rigid_rhs, (0, t[-1]), np.r_[theta0, np.zeros(3)], t_eval=t,
                      rtol=1e-9, atol=1e-11).y.T[:, :3]
    diffs = []
    for ei in (1e3, 1e4):
        model = ArmBeamModel(ModelParams(flexural_rigidity=ei, modes=2, beam_weight=True))
        x = integrate_reference(model, model.state(theta0), t, rtol=1e-9, atol=1e-12)
        diffs.append(np.abs(x[:, :3] - rigid).max())
    # Unactuated, the arm falls (link 3 whips through ~2 rad in 0.5 s). The beam bends under
    # the inertial load of that motion, by a slope of the order of ρK a l³/(6 EI); the
    # difference from the rigid arm must vanish like 1/EI (measured: 4.6e-3 rad at EI = 1e3,
    # 6.2e-4 rad at EI = 1e4, the paper's EI being 20).
    swing = np.abs(rigid[-1] - theta0).max()
    assert swing > 1.0
    assert diffs[0] < 1e-2
    assert diffs[1] < 1e-3
    assert 6 < diffs[0] / diffs[1] < 16

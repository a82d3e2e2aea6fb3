"""Static sag under the beam's weight and root loads against closed-form continuum results."""

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams

# Link 3 horizontal (φ = θ1 + θ2 + θ3 = 0): the weight is a uniform transverse load −ρK g.
HORIZONTAL = np.array([0.5, -0.3, -0.2])


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_static_tip_deflection_under_gravity(preset):
    # Cantilever under uniform load w = ρK g: u(l) = −w l⁴ / (8 EI) (u along n3 = +Y here).
    model = ArmBeamModel(ModelParams.preset_params(preset, beam_weight=True))
    q = model.locked_static_deflection(HORIZONTAL)
    exact = -0.5 * 9.81 * 1.0**4 / (8 * 20.0)
    assert model.tip_deflection(q) == pytest.approx(exact, rel=1e-3)
    # The full equations of motion hold this state at rest with τ = G + G_beam-terms.
    tau = model.G(HORIZONTAL) + model.beam_weight_torque(HORIZONTAL, q)
    ddth, ddq = model.accelerations(HORIZONTAL, q, np.zeros(3), np.zeros(model.n_modes), tau)
    assert np.abs(np.r_[ddth, ddq]).max() < 1e-9


def test_one_mode_is_too_coarse_for_the_static_tolerance():
    # The 1e-3 tolerance can fail: one mode misses the static sag by more than that.
    model = ArmBeamModel(ModelParams(beam_weight=True, modes=1))
    q = model.locked_static_deflection(HORIZONTAL)
    assert abs(model.tip_deflection(q) / (-0.5 * 9.81 / 160) - 1) > 1e-3


def harmonic_clamp_case(n_modes: int):
    """Clamp translating transversally with acceleration cos Ωt (1 m/s², Ω = 10 rad/s), no
    rotation, in steady state at the instant of peak acceleration (model notes 5.3)."""
    model = ArmBeamModel(ModelParams(modes=n_modes, gravity=0.0))
    omega = 10.0
    theta = np.array([2.2, 1.7, 0.2])
    # θ̈ with α̃·θ̈ = 1 (transverse clamp acceleration), Σθ̈ = 0, β·θ̈ = 0, at θ̇ = 0.
    rows = np.array([model.alpha_tilde(theta), np.ones(3), model.beta(theta)])
    ddth = np.linalg.solve(rows, [1.0, 0.0, 0.0])
    # Steady state of m_q q̈ + K q = −p a(t): q = −p cos Ωt / (K − m_q Ω²).
    q = -model.p / (model.K - model.m_q * omega**2)
    ddq = -(omega**2) * q
    # The torque that produces these accelerations, then the model must reproduce them.
    zero = np.zeros(3)
    m_tt, m_tq, r_th, _ = model.generalized_forces(theta, q, zero, np.zeros(n_modes), zero)
    tau = m_tt @ ddth + m_tq @ ddq - r_th
    got = model.accelerations(theta, q, zero, np.zeros(n_modes), tau)
    np.testing.assert_allclose(got[0], ddth, atol=1e-9)
    np.testing.assert_allclose(got[1], ddq, atol=1e-9 * np.abs(ddq).max())
    x = model.state(theta, q)
    return model.root_loads(x, *got), model.root_loads_modal(q)


# Exact continuum solution of the harmonically driven cantilever (EI = 20, ρK = 0.5, l = 1).
EXACT_MOMENT = -0.3065551524
EXACT_SHEAR = 0.5782163481


def test_root_loads_force_summation_converge_fast_modal_slowly():
    errors = {}
    for n in (2, 4, 8, 16):
        (moment, shear), (moment_m, shear_m) = harmonic_clamp_case(n)
        errors[n] = np.abs(np.array([moment / EXACT_MOMENT, shear / EXACT_SHEAR,
                                     moment_m / EXACT_MOMENT, shear_m / EXACT_SHEAR]) - 1)
    # Model notes 5.3 table at N = 8: fs moment 3.3e-9, fs shear 5.4e-8; modal 1.6e-3, 4.4e-2.
    fs_moment, fs_shear, modal_moment, modal_shear = errors[8]
    assert fs_moment < 1e-8
    assert fs_shear < 1e-7
    assert 1e-3 < modal_moment < 3e-3
    assert 3e-2 < modal_shear < 6e-2
    # Rates: force summation ~N⁻⁵ (shear) per doubling; modal shear only ~N⁻¹.
    assert errors[4][1] / errors[8][1] > 20
    assert 1.7 < errors[8][3] / errors[16][3] < 2.3

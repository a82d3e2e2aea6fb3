"""Energy conservation, dissipation, and the fixed-step integrator against the reference."""

import numpy as np
import pytest

from flexbeam_sim.integrators import (
    RK4_STABILITY_LIMIT,
    FixedStepIntegrator,
    integrate_reference,
    max_linearised_frequency,
)
from flexbeam_sim.model import ArmBeamModel, ModelParams

THETA0 = np.array([2.2, 1.7, 0.2])


def deflected_start(model: ArmBeamModel, tip: float = 0.05) -> np.ndarray:
    # Initial tip deflection in the first mode's shape (φ1(1) = 2), arm at rest.
    q = np.zeros(model.n_modes)
    q[0] = tip / 2
    return model.state(THETA0, q)


def fixed_step_energy(model: ArmBeamModel, x0: np.ndarray, duration: float,
                      every: int = 1) -> np.ndarray:
    integ = FixedStepIntegrator(model, 1e-3)
    x, energies = x0, [model.energy(x0)]
    zero = np.zeros(3)
    for k in range(round(duration * 1000)):
        x = integ.step(x, zero)
        if (k + 1) % every == 0:
            energies.append(model.energy(x))
    return np.array(energies)


@pytest.mark.parametrize(('preset', 'modes'), [('paper', 4), ('physical', 2)])
def test_adaptive_energy_drift_below_1e_6_over_10_s(preset, modes):
    # τ = 0, g = 0, no damping: T + U is conserved by the exact flow. Few modes keep the run
    # short (DOP853's step is stability-limited, ∝ 1/ω_max); N = 8 over 1 s below.
    model = ArmBeamModel(ModelParams.preset_params(preset, modes=modes, gravity=0.0,
                                                   damping_ratio=0.0))
    x0 = deflected_start(model)
    xs = integrate_reference(model, x0, np.linspace(0, 10, 41))
    e = np.array([model.energy(x) for x in xs])
    assert np.abs(e / e[0] - 1).max() < 1e-6


def test_adaptive_energy_drift_default_modes():
    # N = 8 over 1 s (≈ 3 s of CPU; 10 s took 33 s and never ran in CI): measured 9.7e-13,
    # 1.9e-12 over 2 s, growing about linearly, so far below 1e-6 over 10 s as well.
    model = ArmBeamModel(ModelParams(gravity=0.0))
    xs = integrate_reference(model, deflected_start(model), np.linspace(0, 1, 11))
    e = np.array([model.energy(x) for x in xs])
    assert np.abs(e / e[0] - 1).max() < 1e-10


def test_fixed_step_energy_drift_below_1e_3_over_10_s():
    # Default N = 8, 1 kHz. Measured drift 8.5e-6 (RK4 damps the top modes slightly).
    model = ArmBeamModel(ModelParams(gravity=0.0))
    e = fixed_step_energy(model, deflected_start(model), 10.0, every=100)
    assert np.abs(e / e[0] - 1).max() < 1e-3


def test_fixed_step_stable_and_accurate_at_twice_the_default_modes():
    # N = 16: the top mode (~1.5e4 rad/s) would make plain RK4 at 1 ms unstable; the
    # sub-steps keep it stable and the result matches the adaptive reference.
    model = ArmBeamModel(ModelParams(modes=16))
    integ = FixedStepIntegrator(model, 1e-3)
    assert model.omega_clamped[-1] * 1e-3 > RK4_STABILITY_LIMIT
    assert integ.omega_max * integ.h <= 1.0
    x0 = deflected_start(model, tip=0.02)
    tau = model.G(THETA0) + np.array([1.0, -0.5, 0.2])
    x = x0
    for _ in range(300):
        x = integ.step(x, tau)
    ref = integrate_reference(model, x0, np.array([0.0, 0.3]), torque=lambda t, y: tau)[-1]
    n = model.n_dof
    np.testing.assert_allclose(x[:n], ref[:n], rtol=0, atol=1e-8)
    np.testing.assert_allclose(x[n:], ref[n:], rtol=0, atol=1e-4)


def test_plain_rk4_at_one_millisecond_is_unstable():
    # Why the sub-steps exist: one RK4 step per period blows up at the default N = 8.
    model = ArmBeamModel(ModelParams(gravity=0.0))
    integ = FixedStepIntegrator(model, 1e-3)
    assert integ.substeps > 1
    integ.substeps, integ.h = 1, 1e-3
    x = deflected_start(model)
    with np.errstate(over='ignore', invalid='ignore'):
        for _ in range(500):
            x = integ.step(x, np.zeros(3))
    assert not np.all(np.abs(x) < 1e3)


def test_damping_energy_never_increases():
    # Physical preset (weight, floating frame, stiffening, ζ = 0.005), τ = 0, the arm hanging
    # near its stable pose and swinging, the beam deflected: T + U may only decrease (checked
    # every step, up to round-off). (Started from the paper's pose, the unactuated arm falls
    # and whips the beam to |u(l)| > 0.5 l, outside the small-deflection model.)
    model = ArmBeamModel(ModelParams.preset_params('physical', modes=4))
    q = np.zeros(model.n_modes)
    q[0] = 0.025
    x0 = model.state(np.array([-np.pi / 2 + 0.2, 0.1, -0.1]), q)
    e = fixed_step_energy(model, x0, 2.0)
    assert np.diff(e).max() <= 1e-12 * np.abs(e).max()
    assert e[-1] < e[0] - 1e-6


def test_max_linearised_frequency_bounds_clamped_and_coupled():
    model = ArmBeamModel(ModelParams())
    omega = max_linearised_frequency(model)
    # The free arm reduces the effective mode mass, so ω_max exceeds the clamped value.
    assert omega > model.omega_clamped[-1]
    assert omega < 1.3 * model.omega_clamped[-1]


def test_integrator_rejects_bad_settings(paper_model):
    with pytest.raises(ValueError, match='courant'):
        FixedStepIntegrator(paper_model, 1e-3, courant=3.0)
    with pytest.raises(ValueError, match='dt must be > 0'):
        FixedStepIntegrator(paper_model, 0.0)

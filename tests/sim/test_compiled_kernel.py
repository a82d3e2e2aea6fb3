"""The optional compiled RK4 kernel gives the numbers of the numpy path (ArmBeamModel.rhs)."""

import numpy as np
import pytest

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_sim.integrators import FixedStepIntegrator, rk4_step
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.plant import Plant

from .kernel_checks import assert_energy_and_root_loads_match, random_state

pytest.importorskip('numba')

CASES = [
    {},
    {'modes': 3},
    {'modes': 16},
    {'beam_weight': True},
    {'beam_weight': True, 'damping_ratio': 0.01},
]


@pytest.mark.parametrize('kwargs', CASES)
def test_compiled_rhs_equals_the_model(kwargs, rng):
    model = ArmBeamModel(ModelParams(**kwargs))
    f = compiled.rhs_function(model)
    assert f is not None
    for _ in range(50):
        x, tau = random_state(model, rng), 10.0 * rng.normal(size=3)
        expected = model.rhs(x, tau)
        np.testing.assert_allclose(f(x, tau), expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize('kwargs', CASES[:2])
def test_compiled_period_equals_numpy_rk4_sub_steps(kwargs, rng):
    model = ArmBeamModel(ModelParams(**kwargs))
    integ = FixedStepIntegrator(model, 1e-3)
    assert integ.kernel is not None
    x, tau = random_state(model, rng), model.G(np.array([2.2, 1.7, 0.2]))
    fast = slow = x
    for _ in range(100):
        fast = integ.step(fast, tau)
        for _ in range(integ.substeps):
            slow = rk4_step(lambda y: model.rhs(y, tau), slow, integ.h)
    np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-11)


def test_models_with_floating_frame_or_stiffening_are_compiled_too():
    model = ArmBeamModel(ModelParams.preset_params('physical', modes=2))
    assert compiled.period_kernel(model) is not None
    assert FixedStepIntegrator(model, 1e-3, kernels='compiled').kernel is not None


def test_the_kernels_option_chooses_the_path():
    model = ArmBeamModel(ModelParams(modes=2))
    assert FixedStepIntegrator(model, 1e-3, kernels='numpy').kernel is None
    assert FixedStepIntegrator(model, 1e-3, kernels='auto').kernel is not None
    with pytest.raises(ParameterError, match=r'sim\.kernels: expected auto, compiled or numpy'):
        FixedStepIntegrator(model, 1e-3, kernels='fast')


# ---------------------------------------------------------------- the plant's one call per period


@pytest.mark.parametrize('kwargs', CASES)
def test_compiled_energy_and_root_loads_equal_the_model(kwargs, rng):
    model = ArmBeamModel(ModelParams(**kwargs))
    kernel = compiled.period_kernel(model)
    assert kernel is not None
    for _ in range(50):
        x, tau = random_state(model, rng), 10.0 * rng.normal(size=3)
        assert_energy_and_root_loads_match(kernel, model, x, tau)


@pytest.mark.parametrize('kwargs', CASES[::2])
def test_advance_reports_finite_state_exact_work_and_energy(kwargs, rng):
    model = ArmBeamModel(ModelParams(**kwargs))
    integ = FixedStepIntegrator(model, 1e-3)
    assert integ.kernel is not None
    x, tau = random_state(model, rng), model.G(np.array([2.2, 1.7, 0.2])) + 1.0
    expected = integ.step(x, tau)  # x unchanged by step
    info = np.full(3, np.nan)
    y = x.copy()
    integ.advance(y, tau, info)
    np.testing.assert_array_equal(y, expected)
    assert info[0] == 1.0
    # W = τ·Δθ, the exact work of the held torque (blowup.py), to round-off.
    assert info[1] == pytest.approx(float(tau @ (y[:3] - x[:3])), rel=1e-12, abs=1e-15)
    assert info[2] == pytest.approx(model.energy(y), rel=1e-12)


def test_advance_flags_a_non_finite_torque_or_state():
    model = ArmBeamModel(ModelParams(modes=3))
    integ = FixedStepIntegrator(model, 1e-3)
    x = model.state(np.array([2.2, 1.7, 0.2]))
    info = np.zeros(3)
    y = x.copy()
    integ.advance(y, np.array([0.0, np.nan, 0.0]), info)
    assert info[0] == -1.0
    np.testing.assert_array_equal(y, x)  # untouched
    y[4] = np.inf
    integ.advance(y, np.zeros(3), info)
    assert info[0] == 0.0


def numpy_plant(model: ArmBeamModel, **kwargs) -> Plant:
    plant = Plant(model, kernels='numpy', **kwargs)
    assert plant.integrator.kernel is None
    return plant


@pytest.mark.parametrize('kwargs', [{}, {'beam_weight': True, 'damping_ratio': 0.01}])
def test_compiled_plant_gives_the_numbers_of_the_numpy_plant(kwargs):
    model = ArmBeamModel(ModelParams(**kwargs))
    fast = Plant(model, tip0=0.02)
    slow = numpy_plant(model, tip0=0.02)
    assert fast.integrator.kernel is not None
    for k in range(100):
        tau = model.G(fast.state[:3]) + np.sin(0.1 * k)
        fast.step(tau)
        slow.step(tau.copy())
    np.testing.assert_allclose(fast.state, slow.state, rtol=1e-9, atol=1e-11)
    assert fast.blowup.work == pytest.approx(slow.blowup.work, rel=1e-9, abs=1e-12)
    truth = slow.truth([model.l])
    assert fast.tip_deflection() == pytest.approx(truth.tip, rel=1e-9)
    np.testing.assert_allclose(fast.root_loads(), (truth.root_moment, truth.root_shear),
                               rtol=1e-9)
    np.testing.assert_allclose(slow.root_loads(), (truth.root_moment, truth.root_shear),
                               rtol=1e-12)


def test_compiled_plant_takes_any_torque_layout():
    model = ArmBeamModel(ModelParams(modes=3))
    plants = [Plant(model, tip0=0.01) for _ in range(4)]
    tau = model.G(plants[0].state[:3])
    strided = np.zeros(6)
    strided[::2] = tau
    for plant, given in zip(plants, [tau, tau.tolist(), strided[::2], tau.astype(np.float32)],
                            strict=True):
        for _ in range(5):
            plant.step(given)
    for plant in plants[1:3]:
        np.testing.assert_array_equal(plant.state, plants[0].state)
    np.testing.assert_allclose(plants[3].state, plants[0].state, rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match='tau: expected 3 finite numbers'):
        plants[0].step(np.array([0.0, np.inf, 0.0]))


def test_advance_follows_sub_steps_set_on_the_integrator(rng):
    model = ArmBeamModel(ModelParams(modes=3))
    integ = FixedStepIntegrator(model, 1e-3)
    integ.substeps, integ.h = 2 * integ.substeps, 0.5 * integ.h
    x, tau = random_state(model, rng), np.ones(3)
    slow = x
    for _ in range(integ.substeps):
        slow = rk4_step(lambda y: model.rhs(y, tau), slow, integ.h)
    info = np.zeros(3)
    integ.advance(x, tau, info)
    np.testing.assert_allclose(x, slow, rtol=1e-12, atol=1e-14)

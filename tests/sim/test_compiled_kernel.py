"""The optional compiled RK4 kernel gives the numbers of the numpy path (ArmBeamModel.rhs)."""

import numpy as np
import pytest

from flexbeam_sim.integrators import FixedStepIntegrator, rk4_step
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled

pytest.importorskip('numba')
needs_kernel = pytest.mark.skipif(not compiled.available(),
                                  reason='compiled kernel switched off (FLEXBEAM_COMPILED=0)')

CASES = [
    {},
    {'modes': 3},
    {'modes': 16},
    {'beam_weight': True},
    {'beam_weight': True, 'damping_ratio': 0.01},
]


def random_state(model: ArmBeamModel, rng: np.random.Generator) -> np.ndarray:
    x = rng.normal(size=model.n_state)
    x[3:model.n_dof] *= 0.01  # centimetre modal coordinates
    return x


@needs_kernel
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


@needs_kernel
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


def test_models_with_floating_frame_or_stiffening_use_the_numpy_path():
    model = ArmBeamModel(ModelParams.preset_params('physical', modes=2))
    assert not compiled.supports(model)
    assert compiled.period_kernel(model) is None
    assert FixedStepIntegrator(model, 1e-3).kernel is None


def test_the_kernel_can_be_switched_off(monkeypatch):
    monkeypatch.setenv('FLEXBEAM_COMPILED', '0')
    assert not compiled.available()
    assert FixedStepIntegrator(ArmBeamModel(ModelParams(modes=2)), 1e-3).kernel is None

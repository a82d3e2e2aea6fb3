"""Shared helpers of the sim tests: models and random states."""

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams


def random_state(model: ArmBeamModel, rng: np.random.Generator, q_scale: float = 0.02,
                 rate: float = 1.0) -> np.ndarray:
    """A random state: θ anywhere, |q| ~ q_scale [m], |θ̇| ~ rate [rad/s], |q̇| ~ 10 q_scale."""
    n = model.n_modes
    return np.concatenate((rng.uniform(-np.pi, np.pi, 3), q_scale * rng.normal(size=n),
                           rate * rng.normal(size=3), 10 * q_scale * rng.normal(size=n)))


@pytest.fixture
def state_of(rng: np.random.Generator):
    """random_state bound to the seeded generator."""

    def make(model: ArmBeamModel, q_scale: float = 0.02, rate: float = 1.0) -> np.ndarray:
        return random_state(model, rng, q_scale, rate)

    return make


@pytest.fixture(scope='session')
def paper_model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams())


@pytest.fixture(scope='session')
def physical_model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams.preset_params('physical'))

"""Checks shared by the compiled plant-kernel tests (paper model and full model)."""

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, compiled


def random_state(model: ArmBeamModel, rng: np.random.Generator) -> np.ndarray:
    """A random state with centimetre modal coordinates."""
    x = rng.normal(size=model.n_state)
    x[3:model.n_dof] *= 0.01
    return x


def assert_energy_and_root_loads_match(kernel: compiled.PeriodKernel, model: ArmBeamModel,
                                       x: np.ndarray, tau: np.ndarray) -> None:
    """The kernel's E(x) and EI u''(0), EI u'''(0) equal ArmBeamModel's to 1e-12."""
    assert kernel.energy(x) == pytest.approx(model.energy(x), rel=1e-12, abs=1e-12)
    n = model.n_dof
    acc = model.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], tau)
    expected = np.array(model.root_loads(x, *acc))
    np.testing.assert_allclose(kernel.root_loads(x, tau), expected, rtol=1e-12,
                               atol=1e-12 * np.abs(expected).max())

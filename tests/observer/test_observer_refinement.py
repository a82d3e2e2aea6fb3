"""Convergence in the discretisation: the observer's û approaches the plant's u as N grows.

The plant has N = 16 modes (the reference); observers with N = 1, 2, 4, 8 modes are driven by
its measurements, starting from the plant's state (no offset), over 0.5 s of the paper
scenario, the period with the largest beam motion. Their error is the truncation of their own
model plus the sampling error of the 1 kHz measurements (midpoint coefficients). Measured
max_t ‖û − u‖ [m^{3/2}]: N = 1: 1.1e-4, 2: 1.2e-5, 4: 8.4e-7, 8: 6.05e-7, 12: 6.04e-7. From
N = 8 on the sampling error (≈ 6e-7, second order in the period, see
test_observer_exactness) is the floor, so the study stops at N = 8.
"""

import itertools

import numpy as np
from observer_scenario import parameters, simulate_plant
import pytest

from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

PLANT_MODES = 16
OBSERVER_MODES = (1, 2, 4, 8)
NO_OFFSET = 'observer.initial_offset:=[0.0, 0.0, 0.0]'


@pytest.fixture(scope='module')
def field_errors() -> dict[int, tuple[float, float]]:
    params = parameters(f'beam.modes:={PLANT_MODES}', NO_OFFSET)
    plant = simulate_plant(params, 0.5)
    n = plant.model.n_dof
    r = np.linspace(0.0, plant.model.l, 201)
    truth = plant.x[:, 3:n] @ plant.model.shape_matrix(r).T
    result = {}
    for modes in OBSERVER_MODES:
        obs_params = parameters(f'observer.beam.modes:={modes}', NO_OFFSET)
        model = ArmBeamModel(ModelParams.from_parameters(obs_params, scope='observer'))
        observer = Observer(model, obs_params)
        field, root = [], []
        for t, x, tau in zip(plant.t, plant.x, plant.tau, strict=True):
            estimate = observer.update(t, x[:3], x[n:n + 3], tau)
            field.append(estimate.deflection(r))
            root.append(estimate.root_moment)
        error = np.array(field) - truth
        # max over time of the L2 norm over r (trapezoid on 201 points) [m^{3/2}]
        l2 = np.sqrt(np.sum(0.5 * (error[:, 1:] ** 2 + error[:, :-1] ** 2) * np.diff(r), axis=1))
        result[modes] = (float(l2.max()), float(np.abs(error[:, -1]).max()))
    return result


def test_field_estimate_converges_with_the_modes(
        field_errors: dict[int, tuple[float, float]]) -> None:
    # Both the field error ‖û − u‖ and the tip error fall monotonically with N, from N = 1 to
    # N = 8 by more than a factor 30.
    l2 = [field_errors[m][0] for m in OBSERVER_MODES]
    tip = [field_errors[m][1] for m in OBSERVER_MODES]
    assert all(a > b for a, b in itertools.pairwise(l2)), l2
    assert all(a > b for a, b in itertools.pairwise(tip)), tip
    assert l2[0] / l2[-1] > 30.0

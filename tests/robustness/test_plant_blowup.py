"""The real plant's blow-up monitor: silent on every preset, loud on an unstable integration."""

import numpy as np
import pytest

from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.blowup import PlantBlowupError
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant


def pd_gravity(plant: Plant, model: ArmBeamModel) -> np.ndarray:
    _, theta, dtheta = plant.measurement()
    target = np.array([2.3, 1.8, 0.1])
    return (
        model.G(theta)
        - np.array([50.0, 20.0, 12.0]) * (theta - target)
        - np.array([45.0, 20.0, 9.0]) * dtheta
    )


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_no_false_alarm_in_a_driven_run(preset):
    params = load_parameters(None, [f'model.preset:={preset}', 'beam.modes:=4'])
    model = ArmBeamModel(ModelParams.from_parameters(params))
    plant = Plant.from_parameters(params, model)
    for _ in range(600):  # the initial torque step excites every mode
        plant.step(pd_gravity(plant, model))
    assert np.all(np.isfinite(plant.state))


def test_an_unstable_integration_stops_the_plant_with_a_clear_message():
    params = load_parameters(None, ['beam.modes:=8'])
    model = ArmBeamModel(ModelParams.from_parameters(params))
    plant = Plant.from_parameters(params, model)
    # One RK4 step per period: ω_max h is beyond RK4's stability limit 2√2 for mode 8.
    assert plant.integrator.omega_max * plant.dt > 2 * np.sqrt(2)
    plant.integrator.substeps = 1
    plant.integrator.h = plant.dt

    def run() -> None:
        for _ in range(2000):
            plant.step(pd_gravity(plant, model))

    with pytest.raises(PlantBlowupError, match='energy grew') as info:
        run()
    assert 'sim.rate_hz' in str(info.value)  # says what to change
    assert np.all(np.isfinite(plant.state))  # stopped before the state overflowed

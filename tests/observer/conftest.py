"""Session fixtures of the observer tests: one 10 s paper-scenario plant run, replayed."""

from observer_scenario import ObserverRecord, PlantRecord, parameters, replay, simulate_plant
import pytest

from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

#: The paper's simulation time [s] ("Simulation": 10 s).
PAPER_DURATION = 10.0


@pytest.fixture(scope='session')
def paper_plant() -> PlantRecord:
    """Plant of the paper scenario at sim.rate_hz = 1 kHz for 10 s (PD + G on true states)."""
    return simulate_plant(parameters(), PAPER_DURATION)


def _replay(plant: PlantRecord, *overrides: str) -> ObserverRecord:
    params = parameters(*overrides)
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    return replay(Observer(model, params), plant)


@pytest.fixture(scope='session')
def paper_run(paper_plant: PlantRecord) -> ObserverRecord:
    """The paper's observer (corrected sign) over the paper scenario."""
    return _replay(paper_plant)


@pytest.fixture(scope='session')
def injected_run(paper_plant: PlantRecord) -> ObserverRecord:
    """The injected variant over the same plant run."""
    return _replay(paper_plant, 'observer.variant:=injected')

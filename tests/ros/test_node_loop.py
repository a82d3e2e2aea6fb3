"""The node executables over DDS: lockstep equals `flexbeam sil`, paced stays the loop.

Both layouts: the plant, observer and controller (``split``), and the plant and the combined
observer_controller (``combined``, the launch files' default). Real rclpy and DDS (skipped
without: conftest). Each test starts the installed executables
with the paper params file, waits for the plant's "loop is closed", lets it run, stops every
node with a signal and reads the exit summaries (`tests.ros.node_processes`).
"""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.params.schema import load_parameters
from tests.ros.node_processes import (
    LAYOUTS,
    PARAMS,
    answered,
    law_answers,
    nodes,
    plant_summary,
    stop,
    wait_for,
)

START = 60.0  # s of wall time the nodes may take to start (imports, numba compilation)


def _sil_theta(overrides: list[str], t: float) -> np.ndarray:
    loop = ClosedLoop(load_parameters(PARAMS, overrides))
    loop.run(t)
    return loop.plant.measurement()[1]


@pytest.mark.parametrize('layout', LAYOUTS)
def test_lockstep_equals_flexbeam_sil(layout: str) -> None:
    loop = LAYOUTS[layout]
    overrides = ['sim.real_time_factor:=0.0']
    with nodes(loop, overrides) as started:
        wait_for(started['plant'], 'the loop is closed', START)
        time.sleep(2.0)
        codes = stop(started)
        plant = plant_summary(started['plant'].output())
    assert codes == dict.fromkeys(loop, 0)
    assert plant.timeouts == 0
    np.testing.assert_allclose(plant.theta, _sil_theta(overrides, plant.t), rtol=0, atol=1e-9)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_paced_on_a_loaded_machine_stays_the_loop_of_flexbeam_sil(layout: str) -> None:
    # One more process burning a core: the nodes share what is left, the lag stays bounded.
    loop = LAYOUTS[layout]
    hog = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    try:
        with nodes(loop) as started:
            wait_for(started['plant'], 'the loop is closed', START)
            time.sleep(5.0)
            codes = stop(started)
            plant = plant_summary(started['plant'].output())
            observer = answered(started[loop[1]].output())
            controller = (answered(started[loop[-1]].output())[0],
                          law_answers(started[loop[-1]].output()))
    finally:
        hog.kill()
        hog.wait()
    assert codes == dict.fromkeys(loop, 0)
    assert plant.timeouts == 0
    assert np.all(np.isfinite(plant.theta))
    assert np.max(np.abs(plant.theta - _sil_theta([], plant.t))) < 0.02
    # Every state the plant sent got its estimate and its command by eq. 51, but for the
    # (at most sim.command_lag = 3) in flight when the signal came.
    for received, answers in (observer, controller):
        assert plant.total - 3 <= answers <= received <= plant.total


@pytest.mark.parametrize('signals', [(signal.SIGINT,), (signal.SIGINT, signal.SIGINT),
                                     (signal.SIGTERM,)], ids=['sigint', 'sigint-twice',
                                                              'sigterm'])
@pytest.mark.parametrize('layout', LAYOUTS)
def test_every_node_exits_0_without_a_traceback(signals: tuple[int, ...], layout: str) -> None:
    loop = LAYOUTS[layout]
    with nodes(loop, ['sim.real_time_factor:=0.0']) as started:
        wait_for(started['plant'], 'the loop is closed', START)
        time.sleep(0.5)
        codes = stop(started, signals)
        outputs = {name: node.output() for name, node in started.items()}
    assert codes == dict.fromkeys(loop, 0)
    for name, text in outputs.items():
        assert 'Traceback' not in text, name
        assert 'KeyboardInterrupt' not in text, name

"""Each node's ``main()``: clean exit on Ctrl-C and on external shutdown, node destroyed."""

from collections.abc import Callable

from node_helpers import ros_args
import pytest
from rclpy.executors import ExternalShutdownException
import ros_double

from flexbeam_controller.controller_node import main as controller_main
from flexbeam_observer.observer_node import main as observer_main
from flexbeam_sim.plant_node import main as plant_main

MAINS: dict[str, Callable[[list[str] | None], int]] = {
    'plant': plant_main, 'observer': observer_main, 'controller': controller_main}


@pytest.mark.parametrize('exit_exception', [KeyboardInterrupt, ExternalShutdownException])
@pytest.mark.parametrize('name', sorted(MAINS))
def test_main_exits_cleanly(name: str, exit_exception: type[BaseException]) -> None:
    graph = ros_double.graph()
    graph.spin_exit = exit_exception
    graph.spin_duration = 0.02
    assert MAINS[name](ros_args('beam.modes:=2')) == 0
    assert graph.nodes == []  # destroy_node() ran
    assert graph.subscriptions == graph.publishers == graph.timers == []
    assert not graph.initialized  # rclpy.try_shutdown() ran

"""Each node's ``main()``: clean exit on Ctrl-C and on external shutdown, node destroyed."""

from collections.abc import Callable
import os
import signal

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


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('name', sorted(MAINS))
def test_a_second_signal_during_cleanup_is_no_traceback(
        name: str, signum: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Ctrl-C under ros2 launch: the terminal's SIGINT and launch's; the second one arrives
    # while the node is being destroyed (on a real rclpy, after spin raised).
    from rclpy.node import Node

    destroy = Node.destroy_node

    def destroy_under_signal(self: Node) -> None:
        os.kill(os.getpid(), signum)
        destroy(self)

    monkeypatch.setattr(Node, 'destroy_node', destroy_under_signal)
    graph = ros_double.graph()
    graph.spin_exit = ExternalShutdownException
    graph.spin_duration = 0.01
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    assert MAINS[name](ros_args('beam.modes:=2')) == 0
    assert graph.nodes == []
    # The summary line went out, and the process's own handlers are back.
    assert any(r.severity == 'INFO' and ('samples' in r.message or 'periods' in r.message)
               for r in graph.logs)
    assert {s: signal.getsignal(s) for s in handlers} == handlers


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_node_starts_ends_the_start_up_at_once(
        signum: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Building a node can compile the numba kernels for tens of seconds: a Ctrl-C then must
    # not wait for the compile (it did: 17 s on a real Jazzy, past launch's SIGTERM).
    from flexbeam_sim import plant_node

    build = plant_node.ArmBeamModel
    calls_after_signal = []

    def slow_build(*args: object, **kwargs: object) -> object:
        os.kill(os.getpid(), signum)
        for _ in range(1000):  # the compile: Python code the signal handler can interrupt
            calls_after_signal.append(None)
        return build(*args, **kwargs)

    monkeypatch.setattr(plant_node, 'ArmBeamModel', slow_build)
    graph = ros_double.graph()
    graph.spin_duration = 5.0  # would be reached only if the start-up went on
    assert plant_main(ros_args('beam.modes:=2')) == 0
    assert len(calls_after_signal) < 1000
    assert not graph.initialized  # rclpy.try_shutdown() ran

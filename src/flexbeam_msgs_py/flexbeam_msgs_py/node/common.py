"""The rclpy wiring every flexbeam node shares: parameters, run-time updates, topics, ``main``.

The logic behind it is ROS-free and tested without ROS. A node module composes one
`FlexbeamNode` with its core object and hands its class to `run`.
"""

from collections.abc import Callable, Iterable
import signal
import sys
from typing import Any, Protocol

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
import rclpy.logging
from rclpy.node import Node

from flexbeam_msgs_py.errors import FlexbeamError, ParameterError
from flexbeam_msgs_py.messages import message_class
from flexbeam_msgs_py.node.input_guard import InputGuard
from flexbeam_msgs_py.params.ros import DescriptorData, check_update, declare_schema
from flexbeam_msgs_py.params.schema import Parameters
from flexbeam_msgs_py.topics import Topic

_TYPED_HINT = ('ROS 2 parameters are typed: write a float with a decimal point '
               '(1000.0, [0.0, 0.0, 0.0])')


class FlexbeamNode:
    """An rclpy node with every schema parameter declared and run-time updates validated.

    ``live``: the parameters it applies while running (others are refused with a reason);
    ``on_update(params, changed)`` after accepted changes; ``compiled``: else it says so at start.
    ``node``, ``params`` (current), ``steady`` (a clock ``use_sim_time`` leaves alone).
    """

    def __init__(
        self,
        name: str,
        live: Iterable[str] = (),
        on_update: Callable[[Parameters, frozenset[str]], None] | None = None,
        compiled: bool = True,
    ) -> None:
        self.node = Node(name)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.params = declare_schema(self._declare)
        self._live = frozenset(live)
        self._on_update = on_update
        self._pending: Parameters | None = None
        self.node.add_on_set_parameters_callback(self._validate)
        self.node.add_post_set_parameters_callback(self._apply)
        if not compiled:
            self.logger.info(
                'numba is not installed (or sim.kernels is numpy): the numpy kernels do not '
                'hold a 1 kHz loop in real time; a paced plant falls behind and says so '
                '(docs/ros2.md, "Timing")')

    @property
    def logger(self) -> Any:
        """The node's logger."""
        return self.node.get_logger()

    def steady_seconds(self) -> float:
        """Steady time [s]."""
        return float(self.steady.now().nanoseconds) * 1e-9

    def publisher(self, topic: Topic, name: str | None = None) -> Any:
        """Create a publisher of a contract topic (relative name, so remapping applies).

        Without rclpy's default QoS event handlers, waitables that cost more per 1 kHz period than
        the callback (docs/ros2.md, "Measured on ROS 2"); readers report an incompatible writer.
        """
        return self.node.create_publisher(
            message_class(topic.type), name or topic.name, topic.qos.to_rclpy(),
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    @staticmethod
    def wanted(publisher: Any) -> bool:
        """Whether a publisher has a matched reader, i.e. whether a message is worth building."""
        return bool(publisher.get_subscription_count() > 0)

    def subscribe(self, topic: Topic, callback: Callable[[Any], None]) -> Any:
        """Create a subscription to a contract topic."""
        return self.node.create_subscription(
            message_class(topic.type), topic.name, callback, topic.qos.to_rclpy())

    def guard(self, source: str, lengths: dict[str, int],
              optional: frozenset[str] = frozenset()) -> InputGuard:
        """Input guard of one subscription: counted, rate-limited warnings on the node logger."""
        return InputGuard(
            f'{self.node.get_name()} {source}', lengths, 1.0 / float(self.params['sim.rate_hz']),
            optional=optional, gap_periods=int(self.params['input.gap_periods']),
            warn_interval=float(self.params['input.warn_interval']),
            warn=self.logger.warning, clock=self.steady_seconds)

    def _declare(self, name: str, default: Any, data: DescriptorData) -> Any:
        descriptor = ParameterDescriptor(
            name=data.name, type=data.type, description=data.description,
            additional_constraints=data.additional_constraints, read_only=data.read_only)
        if data.floating_point_range is not None:
            low, high, step = data.floating_point_range
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=low, to_value=high, step=step)]
        if data.integer_range is not None:
            low_i, high_i, step_i = data.integer_range
            descriptor.integer_range = [
                IntegerRange(from_value=low_i, to_value=high_i, step=step_i)]
        try:
            return self.node.declare_parameter(name, default, descriptor).value
        except InvalidParameterTypeException as err:
            msg = f'parameter {name}: {err}; {_TYPED_HINT}'
            raise ParameterError(msg) from None
        except InvalidParameterValueException as err:
            msg = f'parameter {name}: {err}'
            raise ParameterError(msg) from None

    def _validate(self, parameters: list[Any]) -> Any:
        updated, reason = check_update(
            self.params, {p.name: p.value for p in parameters}, self._live)
        if updated is None:
            return SetParametersResult(successful=False, reason=reason)
        self._pending = updated
        return SetParametersResult(successful=True, reason='')

    def _apply(self, parameters: list[Any]) -> None:
        if self._pending is None:
            return
        self.params, self._pending = self._pending, None
        changed = frozenset(p.name for p in parameters) - {'use_sim_time'}
        if changed and self._on_update is not None:
            self._on_update(self.params, changed)
        if changed:
            self.logger.info(f'parameters changed: {", ".join(sorted(changed))}')


class NodeWrapper(Protocol):
    """What `run` needs of a node module's class: its `FlexbeamNode` and an exit summary."""

    base: FlexbeamNode

    def summary(self) -> str:
        """Return one line on what the node did (logged at exit)."""


class _StartUpInterrupted(BaseException):
    """A stop signal arrived while the node was starting: leave at once, exit 0."""


#: The signals that stop a node: a terminal's Ctrl-C (to launch and every node), launch's own
#: SIGINT, and SIGTERM (systemd, docker, launch's escalation).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run(factory: Callable[[], NodeWrapper], args: list[str] | None = None) -> int:
    """Initialise rclpy, spin one node until shutdown, clean up; the body of every ``main``.

    ``factory`` builds the node after ``rclpy.init``; ``args`` default ``sys.argv``. Returns 0
    after SIGINT, SIGTERM or a shutdown, 1 if the node could not start or a callback raised a
    flexbeam error (one line). Once the node spins, a signal is only noted (Python's handler would
    raise KeyboardInterrupt for launch's second SIGINT inside ``destroy_node``); before, it ends
    the start-up at once, as a numba compile would outlast launch's SIGTERM.
    """
    received: list[int] = []
    spinning = False

    def stop(signum: int, _frame: Any) -> None:
        received.append(signum)
        if not spinning:
            raise _StartUpInterrupted  # leave the start-up (a numba compile, seconds) at once

    previous = {signum: signal.signal(signum, stop) for signum in STOP_SIGNALS}
    wrapper: NodeWrapper | None = None
    status = 0
    try:
        rclpy.init(args=sys.argv if args is None else args)
        wrapper = factory()
        spinning = True
        rclpy.spin(wrapper.base.node)
    except (KeyboardInterrupt, ExternalShutdownException, _StartUpInterrupted):
        pass
    except FlexbeamError as err:
        print(f'error: {err}', file=sys.stderr)
        status = 1
    except Exception:
        if not received:
            raise
        # A signal shut the context down under a starting node: it was asked to stop.
    finally:
        if wrapper is not None:
            name, summary = wrapper.base.node.get_name(), wrapper.summary()
            wrapper.base.node.destroy_node()
            # After destroy_node: the node's logger would also try its (shut down) /rosout.
            rclpy.logging.get_logger(name).info(summary)
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return status

"""
Test double of ``rclpy.node.Node`` (Jazzy): parameters, publishers, subscriptions, timers.

Parameter handling follows Jazzy's ``Node``: the type is inferred from the default (an
override of another type raises ``InvalidParameterTypeException``), descriptor ranges are
enforced (edges inclusive, relative tolerance 1e-6), ``read_only`` blocks ``set_parameters``
but not the override at declaration, and on-set / post-set callbacks run for declarations
and for every ``set_parameters`` entry. ``use_sim_time`` is declared at construction and, when
true, a best-effort ``/clock`` subscription drives the node clock, as rclpy's TimeSource does.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
import ros_double

from rclpy.clock import Clock, ROSClock
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NotInitializedException,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
)
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rclpy.topic_endpoint_info import TopicEndpointInfo

PARAM_REL_TOL = 1e-6


class Node:
    """A node of the fake graph."""

    PARAM_REL_TOL = PARAM_REL_TOL

    def __init__(
        self,
        node_name: str,
        *,
        context: Any = None,
        cli_args: list[str] | None = None,
        namespace: str | None = None,
        use_global_arguments: bool = True,
        enable_rosout: bool = True,
        start_parameter_services: bool = True,
        parameter_overrides: list[Parameter] | None = None,
        allow_undeclared_parameters: bool = False,
        automatically_declare_parameters_from_overrides: bool = False,
        enable_logger_service: bool = False,
    ) -> None:
        graph = ros_double.graph()
        if not graph.initialized:
            raise NotInitializedException('cannot create node')
        self._name = node_name
        self._namespace = namespace or '/'
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, ParameterDescriptor] = {}
        self._on_set: list[Callable[[list[Parameter]], SetParametersResult]] = []
        self._post_set: list[Callable[[list[Parameter]], None]] = []
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._timers: list[Timer] = []
        self._overrides = ros_double.node_overrides(node_name, self._namespace)
        if cli_args:
            for name, value in ros_double.parse_ros_args(cli_args).get('/**', []):
                self._overrides[name] = value
        for param in parameter_overrides or []:
            self._overrides[param.name] = param.value
        self._logger = RcutilsLogger(node_name)
        self._clock = ROSClock()
        graph.nodes.append(self)
        use_sim_time = self.declare_parameter('use_sim_time', False).value
        if use_sim_time:
            self._clock._override_ns = 0
            self.create_subscription(
                _clock_type(),
                '/clock',
                self._on_clock,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            )

    def _on_clock(self, msg: Any) -> None:
        self._clock._override_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def get_name(self) -> str:
        """Node name."""
        return self._name

    def get_namespace(self) -> str:
        """Node namespace."""
        return self._namespace

    def get_clock(self) -> Clock:
        """The node's ROS clock."""
        return self._clock

    def get_logger(self) -> RcutilsLogger:
        """The node's logger."""
        return self._logger

    # -- parameters ---------------------------------------------------------------------------

    def declare_parameter(
        self,
        name: str,
        value: Any = None,
        descriptor: ParameterDescriptor | None = None,
        ignore_override: bool = False,
    ) -> Parameter:
        """Declare ``name`` with a default ``value``; a parameter override takes precedence."""
        if name in self._parameters:
            raise ParameterAlreadyDeclaredException([name])
        descriptor = ParameterDescriptor() if descriptor is None else descriptor
        if isinstance(value, Parameter.Type):
            descriptor.type = value.value
            value = None
        elif not descriptor.dynamic_typing:
            descriptor.type = Parameter.Type.from_parameter_value(value).value
            if descriptor.type == ParameterType.PARAMETER_NOT_SET:
                msg = (
                    'Cannot declare a statically typed parameter with default value '
                    'of type PARAMETER_NOT_SET'
                )
                raise ValueError(msg)
        if not ignore_override and name in self._overrides:
            value = self._overrides[name]
        param = Parameter(name, value=value)
        descriptor.name = name
        result = self._check(param, descriptor, check_read_only=False)
        if result.successful:
            result = self._run_on_set([param])
        if not result.successful:
            if result.reason.startswith('Wrong parameter type'):
                raise InvalidParameterTypeException(param, Parameter.Type(descriptor.type).name)
            raise InvalidParameterValueException(name, value, result.reason)
        self._descriptors[name] = descriptor
        self._parameters[name] = param
        self._run_post_set([param])
        return param

    def has_parameter(self, name: str) -> bool:
        """Whether ``name`` is declared."""
        return name in self._parameters

    def get_parameter(self, name: str) -> Parameter:
        """The declared parameter ``name``."""
        if name not in self._parameters:
            raise ParameterNotDeclaredException(name)
        return self._parameters[name]

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """Descriptor of the declared parameter ``name``."""
        if name not in self._descriptors:
            raise ParameterNotDeclaredException(name)
        return self._descriptors[name]

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set each parameter in turn (what ``ros2 param set`` ends in); one result each."""
        results = []
        for param in parameter_list:
            if param.name not in self._parameters:
                raise ParameterNotDeclaredException(param.name)
            result = self._check(param, self._descriptors[param.name], check_read_only=True)
            if result.successful:
                result = self._run_on_set([param])
            if result.successful:
                self._parameters[param.name] = param
                self._run_post_set([param])
            results.append(result)
        return results

    def add_on_set_parameters_callback(
        self, callback: Callable[[list[Parameter]], SetParametersResult]
    ) -> None:
        """Add a validation callback in front of the others."""
        self._on_set.insert(0, callback)

    def add_post_set_parameters_callback(
        self, callback: Callable[[list[Parameter]], None]
    ) -> None:
        """Add a callback run after parameters were set successfully."""
        self._post_set.append(callback)

    def _run_on_set(self, params: list[Parameter]) -> SetParametersResult:
        for callback in self._on_set:
            result = callback(params)
            if not result.successful:
                return result
        return SetParametersResult(successful=True)

    def _run_post_set(self, params: list[Parameter]) -> None:
        for callback in self._post_set:
            callback(params)

    def _check(
        self, param: Parameter, descriptor: ParameterDescriptor, check_read_only: bool
    ) -> SetParametersResult:
        if check_read_only and descriptor.read_only:
            return SetParametersResult(
                successful=False, reason=f'Trying to set a read-only parameter: {param.name}.'
            )
        if not descriptor.dynamic_typing and param.type_.value != descriptor.type:
            return SetParametersResult(
                successful=False,
                reason=(
                    f"Wrong parameter type, expected '{Parameter.Type(descriptor.type)}'"
                    f" got '{param.type_}'"
                ),
            )
        if param.type_ == Parameter.Type.INTEGER and descriptor.integer_range:
            rng = descriptor.integer_range[0]
            return _in_range(param, rng.from_value, rng.to_value, rng.step, exact=True)
        if param.type_ == Parameter.Type.DOUBLE and descriptor.floating_point_range:
            rng = descriptor.floating_point_range[0]
            return _in_range(param, rng.from_value, rng.to_value, rng.step, exact=False)
        return SetParametersResult(successful=True)

    # -- communication ------------------------------------------------------------------------

    def create_publisher(
        self,
        msg_type: Any,
        topic: str,
        qos_profile: QoSProfile | int,
        *,
        callback_group: Any = None,
        event_callbacks: Any = None,
        qos_overriding_options: Any = None,
        publisher_class: Any = Publisher,
    ) -> Publisher:
        """Create a publisher; an int QoS means ``QoSProfile(depth=N)``."""
        qos = _qos(qos_profile)
        pub = Publisher(msg_type, ros_double.resolve(topic, self._name, self._namespace), qos)
        self._publishers.append(pub)
        ros_double.graph().publishers.append(pub)
        return pub

    def create_subscription(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any], None],
        qos_profile: QoSProfile | int,
        *,
        callback_group: Any = None,
        event_callbacks: Any = None,
        qos_overriding_options: Any = None,
        raw: bool = False,
    ) -> Subscription:
        """Create a subscription; an int QoS means ``QoSProfile(depth=N)``."""
        qos = _qos(qos_profile)
        resolved = ros_double.resolve(topic, self._name, self._namespace)
        sub = Subscription(msg_type, resolved, callback, qos)
        self._subscriptions.append(sub)
        ros_double.graph().subscriptions.append(sub)
        return sub

    def create_timer(
        self,
        timer_period_sec: float,
        callback: Callable[[], None],
        callback_group: Any = None,
        clock: Clock | None = None,
        autostart: bool = True,
    ) -> Timer:
        """Create a timer on ``clock`` (the node clock by default)."""
        timer = Timer(
            callback, int(float(timer_period_sec) * 1e9), self._clock if clock is None else clock
        )
        self._timers.append(timer)
        ros_double.graph().timers.append(timer)
        return timer

    def destroy_timer(self, timer: Timer) -> bool:
        """Remove ``timer`` from the node and the graph; whether it was this node's."""
        if timer not in self._timers:
            return False
        self._timers.remove(timer)
        graph = ros_double.graph()
        graph.timers = [t for t in graph.timers if t is not timer]
        return True

    def count_publishers(self, topic_name: str) -> int:
        """Publishers on the topic in the fake graph (relative names in this node's namespace)."""
        name = ros_double.resolve(topic_name, self._name, self._namespace)
        return sum(p.topic_name == name for p in ros_double.graph().publishers)

    def get_publishers_info_by_topic(
        self, topic_name: str, no_mangle: bool = False
    ) -> list[TopicEndpointInfo]:
        """Publishers on the topic in the fake graph, with their node's name and namespace."""
        name = topic_name if no_mangle else ros_double.resolve(
            topic_name, self._name, self._namespace)
        return [
            TopicEndpointInfo(node_name=node._name, node_namespace=node._namespace)
            for node in ros_double.graph().nodes
            for pub in node._publishers
            if pub.topic_name == name
        ]

    def count_subscribers(self, topic_name: str) -> int:
        """Subscriptions on the topic in the fake graph."""
        name = ros_double.resolve(topic_name, self._name, self._namespace)
        return sum(s.topic_name == name for s in ros_double.graph().subscriptions)

    def destroy_node(self) -> None:
        """Remove every entity of this node from the graph."""
        graph = ros_double.graph()
        graph.publishers = [p for p in graph.publishers if p not in self._publishers]
        graph.subscriptions = [s for s in graph.subscriptions if s not in self._subscriptions]
        graph.timers = [t for t in graph.timers if t not in self._timers]
        graph.nodes = [n for n in graph.nodes if n is not self]
        self._publishers, self._subscriptions, self._timers = [], [], []


def _qos(qos_profile: QoSProfile | int) -> QoSProfile:
    if isinstance(qos_profile, QoSProfile):
        return qos_profile
    if isinstance(qos_profile, int):
        return QoSProfile(depth=qos_profile)
    msg = f'Expected QoSProfile or int, but received {type(qos_profile)!r}'
    raise TypeError(msg)


def _clock_type() -> Any:
    from rosgraph_msgs.msg import Clock as ClockMsg

    return ClockMsg


def _in_range(
    param: Parameter, low: float, high: float, step: float, exact: bool
) -> SetParametersResult:
    lo, hi = min(low, high), max(low, high)
    value = param.value

    def close(a: float, b: float) -> bool:
        return a == b if exact else math.isclose(a, b, rel_tol=PARAM_REL_TOL)

    if close(value, lo) or close(value, hi):
        return SetParametersResult(successful=True)
    if not lo < value < hi:
        return SetParametersResult(
            successful=False,
            reason=f'Parameter {param.name} out of range. Min: {lo}, Max: {hi}, value: {value}',
        )
    if step and not close(lo + round((value - lo) / step) * step, value):
        return SetParametersResult(
            successful=False,
            reason=f'The parameter value for {param.name} is not a valid step. '
            f'Min: {lo}, max: {hi}, value: {value}, step: {step}',
        )
    return SetParametersResult(successful=True)

"""The rclpy test double has exactly the signatures of rclpy (Jazzy) that the nodes call.

The table below was written by reading the sources (none of them is committed here):

* ros2/rclpy, branch ``jazzy`` at 85415f713bf7f03152799496dc4287a75df1fc36 (2024-12-18):
  ``rclpy/rclpy/__init__.py``, ``utilities.py``, ``node.py``, ``parameter.py``, ``qos.py``,
  ``clock.py``, ``time.py``, ``timer.py``, ``publisher.py``, ``executors.py``,
  ``exceptions.py``, ``logging.py``, ``impl/rcutils_logger.py``, ``event_handler.py``,
  ``topic_endpoint_info.py`` (the last two checked against the installed rclpy 7.1.3);
* ros2/rcl_interfaces, branch ``jazzy`` at 003987ecb81a32802ab27dd6d325b8c6b8b813cc:
  ``rcl_interfaces/msg/{ParameterDescriptor,FloatingPointRange,IntegerRange,
  SetParametersResult,ParameterType}.msg``.

Each entry lists the parameters in order: ``name``, ``name=default`` (default as its Python
literal, or ``...`` where the default is an object such as ``Publisher``), ``*`` for the start
of keyword-only parameters, ``**kwargs``. Type annotations are not compared. Classes are
given by their constructor; rclpy's ``Clock`` builds itself in ``__new__``, which
``inspect.signature`` reads the same way.
"""

import ast
import importlib
import inspect
from typing import Any

import pytest

JAZZY_SIGNATURES: dict[str, str] = {
    'rclpy.init': '*, args=None, context=None, domain_id=None, signal_handler_options=None',
    'rclpy.ok': '*, context=None',
    'rclpy.shutdown': '*, context=None, uninstall_handlers=None',
    'rclpy.try_shutdown': '*, context=None',
    'rclpy.spin': 'node, executor=None',
    'rclpy.spin_once': 'node, *, executor=None, timeout_sec=None',
    'rclpy.node.Node': (
        'node_name, *, context=None, cli_args=None, namespace=None, use_global_arguments=True, '
        'enable_rosout=True, start_parameter_services=True, parameter_overrides=None, '
        'allow_undeclared_parameters=False, '
        'automatically_declare_parameters_from_overrides=False, enable_logger_service=False'
    ),
    'rclpy.node.Node.get_name': 'self',
    'rclpy.node.Node.get_namespace': 'self',
    'rclpy.node.Node.get_clock': 'self',
    'rclpy.node.Node.get_logger': 'self',
    'rclpy.node.Node.declare_parameter': (
        'self, name, value=None, descriptor=None, ignore_override=False'
    ),
    'rclpy.node.Node.has_parameter': 'self, name',
    'rclpy.node.Node.get_parameter': 'self, name',
    'rclpy.node.Node.describe_parameter': 'self, name',
    'rclpy.node.Node.set_parameters': 'self, parameter_list',
    'rclpy.node.Node.add_on_set_parameters_callback': 'self, callback',
    'rclpy.node.Node.add_post_set_parameters_callback': 'self, callback',
    'rclpy.node.Node.create_publisher': (
        'self, msg_type, topic, qos_profile, *, callback_group=None, event_callbacks=None, '
        'qos_overriding_options=None, publisher_class=...'
    ),
    'rclpy.node.Node.create_subscription': (
        'self, msg_type, topic, callback, qos_profile, *, callback_group=None, '
        'event_callbacks=None, qos_overriding_options=None, raw=False'
    ),
    'rclpy.node.Node.create_timer': (
        'self, timer_period_sec, callback, callback_group=None, clock=None, autostart=True'
    ),
    'rclpy.node.Node.destroy_node': 'self',
    'rclpy.node.Node.count_publishers': 'self, topic_name',
    'rclpy.node.Node.destroy_timer': 'self, timer',
    'rclpy.node.Node.count_subscribers': 'self, topic_name',
    'rclpy.node.Node.get_publishers_info_by_topic': 'self, topic_name, no_mangle=False',
    'rclpy.publisher.Publisher.publish': 'self, msg',
    'rclpy.event_handler.PublisherEventCallbacks': (
        '*, deadline=None, liveliness=None, incompatible_qos=None, incompatible_type=None, '
        'matched=None, use_default_callbacks=True'
    ),
    'rclpy.publisher.Publisher.get_subscription_count': 'self',
    'rclpy.subscription.Subscription.get_publisher_count': 'self',
    'rclpy.timer.Timer.is_ready': 'self',
    'rclpy.timer.Timer.is_canceled': 'self',
    'rclpy.timer.Timer.cancel': 'self',
    'rclpy.parameter.Parameter': 'name, type_=None, value=None',
    'rclpy.parameter.Parameter.Type.from_parameter_value': 'parameter_value',
    'rclpy.parameter.Parameter.Type.check': 'self, parameter_value',
    'rclpy.qos.QoSProfile': '**kwargs',
    'rclpy.clock.Clock': '*, clock_type=...',
    'rclpy.clock.Clock.now': 'self',
    'rclpy.time.Time': '*, seconds=0, nanoseconds=0, clock_type=...',
    'rclpy.time.Time.seconds_nanoseconds': 'self',
    'rclpy.time.Time.to_msg': 'self',
    'rclpy.time.Time.from_msg': 'msg, clock_type=...',
    'rclpy.logging.get_logger': 'name',
    'rclpy.impl.rcutils_logger.RcutilsLogger': "name=''",
    'rclpy.impl.rcutils_logger.RcutilsLogger.log': 'self, message, severity, **kwargs',
    'rclpy.impl.rcutils_logger.RcutilsLogger.debug': 'self, message, **kwargs',
    'rclpy.impl.rcutils_logger.RcutilsLogger.info': 'self, message, **kwargs',
    'rclpy.impl.rcutils_logger.RcutilsLogger.warning': 'self, message, **kwargs',
    'rclpy.impl.rcutils_logger.RcutilsLogger.error': 'self, message, **kwargs',
    'rclpy.impl.rcutils_logger.RcutilsLogger.fatal': 'self, message, **kwargs',
    'rclpy.executors.ExternalShutdownException': '*args, **kwargs',
    'rclpy.exceptions.NotInitializedException': 'message=None',
    'rclpy.exceptions.ParameterException': 'error_msg, parameters',
    'rclpy.exceptions.ParameterNotDeclaredException': 'parameters',
    'rclpy.exceptions.ParameterAlreadyDeclaredException': 'parameters',
    'rclpy.exceptions.InvalidParameterTypeException': 'desired_parameter, expected_type',
    'rclpy.exceptions.InvalidParameterValueException': 'parameter, value, reason',
    # rcl_interfaces messages: every field is a keyword with the .msg default.
    'rcl_interfaces.msg.ParameterDescriptor': (
        "name='', type=0, description='', additional_constraints='', read_only=False, "
        'dynamic_typing=False, floating_point_range=..., integer_range=...'
    ),
    'rcl_interfaces.msg.FloatingPointRange': 'from_value=0.0, to_value=0.0, step=0.0',
    'rcl_interfaces.msg.IntegerRange': 'from_value=0, to_value=0, step=0',
    'rcl_interfaces.msg.SetParametersResult': "successful=False, reason=''",
}

#: Properties and attributes (no signature) the nodes or the double's users read.
JAZZY_ATTRIBUTES: dict[str, tuple[str, ...]] = {
    'rclpy.node.Node': ('PARAM_REL_TOL',),
    'rclpy.publisher.Publisher': ('msg_type', 'topic', 'qos_profile', 'topic_name'),
    'rclpy.subscription.Subscription': (
        'msg_type',
        'topic',
        'qos_profile',
        'topic_name',
        'callback',
    ),
    'rclpy.timer.Timer': ('callback', 'timer_period_ns', 'clock'),
    'rclpy.topic_endpoint_info.TopicEndpointInfo': ('node_name', 'node_namespace'),
    'rclpy.parameter.Parameter': ('name', 'type_', 'value'),
    'rclpy.qos.QoSProfile': ('history', 'depth', 'reliability', 'durability'),
    'rclpy.clock.Clock': ('clock_type',),
    'rclpy.clock.ROSClock': ('ros_time_is_active',),
    'rclpy.time.Time': ('nanoseconds', 'clock_type'),
    'rclpy.impl.rcutils_logger.RcutilsLogger': ('name', 'contexts'),
}

#: Enumerations as ``rclpy`` (rmw / rcl_interfaces) defines their members.
JAZZY_ENUMS: dict[str, dict[str, int]] = {
    'rclpy.qos.HistoryPolicy': {'SYSTEM_DEFAULT': 0, 'KEEP_LAST': 1, 'KEEP_ALL': 2, 'UNKNOWN': 3},
    'rclpy.qos.ReliabilityPolicy': {
        'SYSTEM_DEFAULT': 0,
        'RELIABLE': 1,
        'BEST_EFFORT': 2,
        'UNKNOWN': 3,
        'BEST_AVAILABLE': 4,
    },
    'rclpy.qos.DurabilityPolicy': {
        'SYSTEM_DEFAULT': 0,
        'TRANSIENT_LOCAL': 1,
        'VOLATILE': 2,
        'UNKNOWN': 3,
        'BEST_AVAILABLE': 4,
    },
    'rclpy.clock.ClockType': {
        'UNINITIALIZED': 0,
        'ROS_TIME': 1,
        'SYSTEM_TIME': 2,
        'STEADY_TIME': 3,
    },
    'rclpy.parameter.Parameter.Type': {
        'NOT_SET': 0,
        'BOOL': 1,
        'INTEGER': 2,
        'DOUBLE': 3,
        'STRING': 4,
        'BYTE_ARRAY': 5,
        'BOOL_ARRAY': 6,
        'INTEGER_ARRAY': 7,
        'DOUBLE_ARRAY': 8,
        'STRING_ARRAY': 9,
    },
    'rcl_interfaces.msg.ParameterType': {
        'PARAMETER_NOT_SET': 0,
        'PARAMETER_BOOL': 1,
        'PARAMETER_INTEGER': 2,
        'PARAMETER_DOUBLE': 3,
        'PARAMETER_STRING': 4,
        'PARAMETER_BYTE_ARRAY': 5,
        'PARAMETER_BOOL_ARRAY': 6,
        'PARAMETER_INTEGER_ARRAY': 7,
        'PARAMETER_DOUBLE_ARRAY': 8,
        'PARAMETER_STRING_ARRAY': 9,
    },
}

#: The double's modules; every public name in them must appear in the tables above.
DOUBLE_MODULES = (
    'rclpy',
    'rclpy.node',
    'rclpy.parameter',
    'rclpy.qos',
    'rclpy.clock',
    'rclpy.time',
    'rclpy.timer',
    'rclpy.publisher',
    'rclpy.subscription',
    'rclpy.executors',
    'rclpy.exceptions',
    'rclpy.impl.rcutils_logger',
    'rcl_interfaces.msg',
)
#: Classes users never construct (rclpy builds them inside Node.create_*).
NODE_MADE = (
    'rclpy.publisher.Publisher',
    'rclpy.subscription.Subscription',
    'rclpy.timer.Timer',
    'rclpy.clock.ROSClock',
)


def _resolve(path: str) -> Any:
    parts = path.split('.')
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module('.'.join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(path)


def _parse(spec: str) -> list[tuple[str, str, str | None]]:
    """(name, kind, default text) for each entry of a table signature."""
    result: list[tuple[str, str, str | None]] = []
    keyword_only = False
    for item in (s.strip() for s in spec.split(',')) if spec else ():
        if item == '*':
            keyword_only = True
        elif item.startswith('**'):
            result.append((item[2:], 'VAR_KEYWORD', None))
        elif item.startswith('*'):
            result.append((item[1:], 'VAR_POSITIONAL', None))
            keyword_only = True
        else:
            name, _, default = item.partition('=')
            kind = 'KEYWORD_ONLY' if keyword_only else 'POSITIONAL_OR_KEYWORD'
            result.append((name, kind, default or None))
    return result


def _actual(obj: Any) -> list[tuple[str, str, str | None]]:
    result: list[tuple[str, str, str | None]] = []
    for param in inspect.signature(obj).parameters.values():
        default = None
        if param.default is not inspect.Parameter.empty:
            try:
                literal = repr(param.default)
                ast.literal_eval(literal)
                default = literal
            except (ValueError, SyntaxError):
                default = '...'
        result.append((param.name, param.kind.name, default))
    return result


@pytest.mark.parametrize('path', sorted(JAZZY_SIGNATURES))
def test_signature_matches_jazzy(path: str) -> None:
    if path == 'rclpy.executors.ExternalShutdownException':
        # An Exception subclass without its own __init__: the builtin (*args, **kwargs).
        assert _resolve(path).__init__ is Exception.__init__
        return
    expected = _parse(JAZZY_SIGNATURES[path])
    actual = _actual(_resolve(path))
    # Defaults given as '...' in the table are objects: only their presence is compared.
    normalised = [
        (n, k, '...' if d is not None and e[2] == '...' else d)
        for (n, k, d), e in zip(actual, expected, strict=False)
    ]
    assert normalised == expected, f'{path}: double {actual} != Jazzy {expected}'


@pytest.mark.parametrize('path', sorted(JAZZY_ATTRIBUTES))
def test_attributes_exist(path: str) -> None:
    cls = _resolve(path)
    instance_attrs = set(inspect.signature(cls).parameters) if path not in NODE_MADE else set()
    for name in JAZZY_ATTRIBUTES[path]:
        in_class = any(name in vars(k) for k in inspect.getmro(cls))
        assert in_class or name in instance_attrs or _set_in_init(cls, name), (path, name)


def _set_in_init(cls: type, name: str) -> bool:
    source = inspect.getsource(cls)
    return f'self.{name} =' in source or f'self.{name}:' in source


@pytest.mark.parametrize('path', sorted(JAZZY_ENUMS))
def test_enum_values_match_jazzy(path: str) -> None:
    enum = _resolve(path)
    members = (
        {m.name: m.value for m in enum}
        if isinstance(enum, type) and hasattr(enum, '__members__')
        else {k: v for k, v in vars(enum).items() if k.isupper()}
    )
    assert members == JAZZY_ENUMS[path]


@pytest.mark.parametrize('module_name', DOUBLE_MODULES)
def test_double_has_no_surface_beyond_jazzy(module_name: str) -> None:
    module = importlib.import_module(module_name)
    known = set(JAZZY_SIGNATURES) | set(JAZZY_ATTRIBUTES) | set(JAZZY_ENUMS) | set(NODE_MADE)
    for name, obj in vars(module).items():
        if name.startswith('_') or inspect.ismodule(obj):
            continue
        defined_here = getattr(obj, '__module__', module_name) == module_name
        if not defined_here or not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        path = f'{module_name}.{name}'
        assert path in known, f'{path} is not in the Jazzy table'
        if inspect.isclass(obj) and path not in JAZZY_ENUMS:
            for attr, member in vars(obj).items():
                if attr.startswith('_') or not callable(member) or inspect.isclass(member):
                    continue
                assert f'{path}.{attr}' in known, f'{path}.{attr} is not in the Jazzy table'

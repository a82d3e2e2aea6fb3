"""ROS 2 parameter declarations of the flexbeam nodes, derived from the parameter schema.

ROS-free (tested without rclpy): the nodes turn `DescriptorData` into ParameterDescriptors and
hand `declare_schema` a wrapper of ``Node.declare_parameter``. ROS 2 parameters are strictly
typed (`ros_value` gives typed defaults); its ranges hold only scalars with inclusive ends, so
the full rule goes to ``additional_constraints`` and `check_update`; and a node gets only the
values it declares, so `declare_schema` declares in dependency order (presets first, observer
mirrors last), each with the default the values read so far imply.
"""

from collections.abc import Callable, Iterable, Mapping, Sequence
import contextlib
from dataclasses import dataclass
import sys
from typing import Any

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.schema import (
    OBSERVER_PREFIX,
    SCHEMA,
    Parameters,
    ParameterSpec,
    build_parameters,
)

#: ``rcl_interfaces/msg/ParameterType`` of each schema kind.
ROS_TYPES: Mapping[str, int] = {'bool': 1, 'int': 2, 'float': 3, 'str': 4, 'float_list': 8,
                                'str_list': 9}

# A FloatingPointRange needs two ends; an open end is the largest double, as
# generate_parameter_library writes it.
_FLOAT_MAX = sys.float_info.max
_INT_MAX = 2**63 - 1


@dataclass(frozen=True)
class DescriptorData:
    """The fields of an ``rcl_interfaces/msg/ParameterDescriptor``, without ROS."""

    name: str
    type: int
    description: str
    additional_constraints: str
    read_only: bool
    floating_point_range: tuple[float, float, float] | None = None
    integer_range: tuple[int, int, int] | None = None


def descriptor_data(spec: ParameterSpec) -> DescriptorData:
    """Return the ROS 2 descriptor fields of one schema parameter."""
    bounded = spec.min is not None or spec.max is not None
    float_range = int_range = None
    if bounded and spec.kind == 'float':
        float_range = (-_FLOAT_MAX if spec.min is None else float(spec.min),
                       _FLOAT_MAX if spec.max is None else float(spec.max), 0.0)
    elif bounded and spec.kind == 'int':
        int_range = (-_INT_MAX if spec.min is None else int(spec.min),
                     _INT_MAX if spec.max is None else int(spec.max), 0)
    return DescriptorData(spec.name, ROS_TYPES[spec.kind], spec.describe(), spec.rule(),
                          spec.read_only, float_range, int_range)


def ros_value(spec: ParameterSpec, value: Any) -> Any:
    """Return ``value`` typed as the ROS 2 parameter expects (floats as float, lists as list)."""
    if spec.kind == 'float':
        return float(value)
    if spec.kind == 'float_list':
        return [float(v) for v in value]
    if spec.kind == 'str_list':
        return [str(v) for v in value]
    return value


def schema_value(spec: ParameterSpec, value: Any) -> Any:
    """Return a ROS 2 parameter value (``array.array``, list, scalar) validated by the schema."""
    if spec.kind in ('float_list', 'str_list') and not isinstance(value, str):
        with contextlib.suppress(TypeError):
            value = list(value)
    return spec.validate(value)


def declaration_order(names: Iterable[str]) -> list[str]:
    """Order ``names`` after what their defaults depend on: presets first, mirrors last."""

    def rank(name: str) -> int:
        if name == 'model.preset':
            return 0
        if name == OBSERVER_PREFIX + 'model.preset':
            return 2
        return 3 if name.startswith(OBSERVER_PREFIX) else 1

    return sorted(names, key=rank)  # stable: the schema's order within a rank


def declare_schema(
    declare: Callable[[str, Any, DescriptorData], Any],
    names: Sequence[str] | None = None,
) -> Parameters:
    """Declare the schema's parameters (default every one) through ``declare``; return the values.

    ``declare(name, typed_default, descriptor)`` returns the effective value (a node wraps
    ``Node.declare_parameter``); the result is what ``load_parameters`` gives for the same file.
    """
    given: dict[str, Any] = {}
    defaults = build_parameters(given)
    for name in declaration_order(SCHEMA if names is None else names):
        spec = SCHEMA[name]
        value = schema_value(
            spec, declare(name, ros_value(spec, defaults[name]), descriptor_data(spec))
        )
        if value != defaults[name]:
            given[name] = value
            defaults = build_parameters(given)
    return defaults


def check_update(
    params: Parameters, changes: Mapping[str, Any], live: Iterable[str]
) -> tuple[Parameters | None, str]:
    """Validate run-time changes to the ``live`` parameters: (updated, '') or (None, reason)."""
    live_names = frozenset(live)
    checked: dict[str, Any] = {}
    for name, value in changes.items():
        if name == 'use_sim_time':
            continue
        spec = SCHEMA.get(name)
        if spec is None:
            return None, f'unknown parameter {name!r}'
        if spec.read_only:
            return None, f'parameter {name} is read-only (fixed when the node starts)'
        if name not in live_names:
            return None, (f'parameter {name} is not applied at run time by this node; '
                          'restart the node with the new value')
        try:
            checked[name] = schema_value(spec, value)
        except ParameterError as err:
            return None, str(err)
    try:
        return params.updated(checked), ''
    except ParameterError as err:
        return None, str(err)

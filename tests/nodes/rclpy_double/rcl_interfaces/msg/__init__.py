"""
Test double of ``rcl_interfaces.msg``: the parameter messages, fields and defaults as in Jazzy.

Plain dataclasses, because rosbags' typestore classes have no field defaults and rclpy
code builds these messages field by field (``ParameterDescriptor()`` then attributes).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class FloatingPointRange:
    """``rcl_interfaces/msg/FloatingPointRange``: from_value, to_value, step (0 = continuous)."""

    from_value: float = 0.0
    to_value: float = 0.0
    step: float = 0.0


@dataclasses.dataclass
class IntegerRange:
    """``rcl_interfaces/msg/IntegerRange``: from_value, to_value, step (0 = any integer)."""

    from_value: int = 0
    to_value: int = 0
    step: int = 0


@dataclasses.dataclass
class ParameterDescriptor:
    """``rcl_interfaces/msg/ParameterDescriptor`` (ranges are sequences of at most one)."""

    name: str = ''
    type: int = 0
    description: str = ''
    additional_constraints: str = ''
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: list[FloatingPointRange] = dataclasses.field(default_factory=list)
    integer_range: list[IntegerRange] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class SetParametersResult:
    """``rcl_interfaces/msg/SetParametersResult``."""

    successful: bool = False
    reason: str = ''


class ParameterType:
    """``rcl_interfaces/msg/ParameterType`` constants."""

    PARAMETER_NOT_SET = 0
    PARAMETER_BOOL = 1
    PARAMETER_INTEGER = 2
    PARAMETER_DOUBLE = 3
    PARAMETER_STRING = 4
    PARAMETER_BYTE_ARRAY = 5
    PARAMETER_BOOL_ARRAY = 6
    PARAMETER_INTEGER_ARRAY = 7
    PARAMETER_DOUBLE_ARRAY = 8
    PARAMETER_STRING_ARRAY = 9

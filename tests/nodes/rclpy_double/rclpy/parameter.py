"""Test double of ``rclpy.parameter``: ``Parameter`` and its ``Type`` rules as in Jazzy."""

from __future__ import annotations

import array
from enum import Enum
from typing import Any

from rcl_interfaces.msg import ParameterType


class Parameter:
    """A named, typed parameter value."""

    class Type(Enum):
        """Parameter types, values as in ``rcl_interfaces/msg/ParameterType``."""

        NOT_SET = ParameterType.PARAMETER_NOT_SET
        BOOL = ParameterType.PARAMETER_BOOL
        INTEGER = ParameterType.PARAMETER_INTEGER
        DOUBLE = ParameterType.PARAMETER_DOUBLE
        STRING = ParameterType.PARAMETER_STRING
        BYTE_ARRAY = ParameterType.PARAMETER_BYTE_ARRAY
        BOOL_ARRAY = ParameterType.PARAMETER_BOOL_ARRAY
        INTEGER_ARRAY = ParameterType.PARAMETER_INTEGER_ARRAY
        DOUBLE_ARRAY = ParameterType.PARAMETER_DOUBLE_ARRAY
        STRING_ARRAY = ParameterType.PARAMETER_STRING_ARRAY

        @classmethod
        def from_parameter_value(cls, parameter_value: Any) -> Parameter.Type:
            """Type of a Python value; an empty list is a BYTE_ARRAY, as in rclpy."""
            if parameter_value is None:
                return cls.NOT_SET
            if isinstance(parameter_value, bool):
                return cls.BOOL
            if isinstance(parameter_value, int):
                return cls.INTEGER
            if isinstance(parameter_value, float):
                return cls.DOUBLE
            if isinstance(parameter_value, str):
                return cls.STRING
            if isinstance(parameter_value, (list, tuple, array.array)):
                for kind, item in (
                    (cls.BYTE_ARRAY, bytes),
                    (cls.BOOL_ARRAY, bool),
                    (cls.INTEGER_ARRAY, int),
                    (cls.DOUBLE_ARRAY, float),
                    (cls.STRING_ARRAY, str),
                ):
                    if all(isinstance(v, item) for v in parameter_value):
                        return kind
                msg = (
                    'The given value is not a list of one of the allowed types '
                    f"'{parameter_value}'."
                )
                raise TypeError(msg)
            msg = f"The given value is not one of the allowed types '{parameter_value}'."
            raise TypeError(msg)

        def check(self, parameter_value: Any) -> bool:
            """Whether ``parameter_value`` is of this type."""
            if self is Parameter.Type.NOT_SET:
                return parameter_value is None
            try:
                found = Parameter.Type.from_parameter_value(parameter_value)
            except TypeError:
                return False
            if isinstance(parameter_value, (list, tuple, array.array)) and not parameter_value:
                return self.name.endswith('_ARRAY')
            return found is self

    def __init__(self, name: str, type_: Parameter.Type | None = None, value: Any = None) -> None:
        if type_ is None:
            type_ = Parameter.Type.from_parameter_value(value)
        if not isinstance(type_, Parameter.Type):
            msg = f"type must be an instance of '{Parameter.Type!r}'"
            raise TypeError(msg)
        if not type_.check(value):
            msg = f"Type '{type_}' and value '{value}' do not agree"
            raise ValueError(msg)
        self._type_ = type_
        self._name = name
        self._value = value

    @property
    def name(self) -> str:
        """Fully qualified parameter name."""
        return self._name

    @property
    def type_(self) -> Parameter.Type:
        """Parameter type."""
        return self._type_

    @property
    def value(self) -> Any:
        """Parameter value."""
        return self._value

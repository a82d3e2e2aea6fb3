"""Test double of ``rclpy.exceptions``: the parameter exceptions rclpy raises."""

from __future__ import annotations

from typing import Any


class ParameterException(Exception):
    """Base exception for parameter-related errors."""

    def __init__(self, error_msg: str, parameters: Any) -> None:
        Exception.__init__(self, f'{error_msg}: {parameters}')


class ParameterNotDeclaredException(ParameterException):
    """Raised when handling an undeclared parameter."""

    def __init__(self, parameters: Any) -> None:
        ParameterException.__init__(self, 'Invalid access to undeclared parameter(s)', parameters)


class ParameterAlreadyDeclaredException(ParameterException):
    """Raised when declaring a parameter twice."""

    def __init__(self, parameters: Any) -> None:
        ParameterException.__init__(self, 'Parameter(s) already declared', parameters)


class InvalidParameterTypeException(ParameterException):
    """Raised when a parameter is rejected for having an invalid type."""

    def __init__(self, desired_parameter: Any, expected_type: Any) -> None:
        from rclpy.parameter import Parameter

        value = desired_parameter.value
        ParameterException.__init__(
            self,
            f"Trying to set parameter '{desired_parameter.name}' to '{value}'"
            f" of type '{Parameter.Type.from_parameter_value(value).name}'"
            f", expecting type '{expected_type}'",
            desired_parameter.name,
        )


class InvalidParameterValueException(ParameterException):
    """Raised when a parameter is rejected by a user callback or its descriptor."""

    def __init__(self, parameter: str, value: Any, reason: str) -> None:
        Exception.__init__(
            self, f'Invalid parameter value ({value}) for parameter. Reason: {reason}'
        )
        self.parameter = parameter


class NotInitializedException(Exception):
    """Raised when creating a node before ``rclpy.init()``."""

    def __init__(self, message: str | None = None) -> None:
        Exception.__init__(self, 'rclpy.init() has not been called', message)

"""Test double of ``rclpy.logging``: named loggers outside any node (no ``/rosout``)."""

from __future__ import annotations

from rclpy.impl.rcutils_logger import RcutilsLogger


def get_logger(name: str) -> RcutilsLogger:
    """A logger named ``name`` (rclpy: a child of the root logger)."""
    if not name:
        raise ValueError('Logger name must not be empty.')
    return RcutilsLogger(name)

"""Test double of ``rclpy.clock_type``."""

from enum import IntEnum


class ClockType(IntEnum):
    """Clock types, values as in rcl."""

    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3

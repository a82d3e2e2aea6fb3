"""Test double of ``rclpy.clock``: system and steady time are the fake graph time."""

from __future__ import annotations

import ros_double

from rclpy.clock_type import ClockType
from rclpy.time import Time

__all__ = ['Clock', 'ClockType', 'ROSClock']


class Clock:
    """A clock of one type; ``ROS_TIME`` returns the ``/clock`` time when sim time is on."""

    def __init__(self, *, clock_type: ClockType = ClockType.SYSTEM_TIME) -> None:
        self._clock_type = clock_type

    @property
    def clock_type(self) -> ClockType:
        """The clock's type."""
        return self._clock_type

    def now(self) -> Time:
        """Current time; a ROS clock with ROS time active returns the last ``/clock`` time."""
        override = getattr(self, '_override_ns', None)
        ns = ros_double.graph().now_ns if override is None else override
        return Time(nanoseconds=ns, clock_type=self._clock_type)


class ROSClock(Clock):
    """ROS time: the fake wall time, or the last ``/clock`` value when ROS time is active."""

    def __init__(self) -> None:
        super().__init__(clock_type=ClockType.ROS_TIME)
        self._override_ns: int | None = None

    @property
    def ros_time_is_active(self) -> bool:
        """Whether the clock follows ``/clock``."""
        return self._override_ns is not None

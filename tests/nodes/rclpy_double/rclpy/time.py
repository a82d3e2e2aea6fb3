"""Test double of ``rclpy.time``."""

from __future__ import annotations

from typing import Any

from rclpy.clock_type import ClockType


class Time:
    """A time point of one clock type, in integer nanoseconds."""

    def __init__(
        self,
        *,
        seconds: float = 0,
        nanoseconds: int = 0,
        clock_type: ClockType = ClockType.SYSTEM_TIME,
    ) -> None:
        if seconds < 0 or nanoseconds < 0:
            msg = 'Seconds and nanoseconds values must not be negative'
            raise ValueError(msg)
        self._ns = int(seconds * 1_000_000_000) + int(nanoseconds)
        self._clock_type = clock_type

    @property
    def nanoseconds(self) -> int:
        """Nanoseconds since the clock's epoch."""
        return self._ns

    @property
    def clock_type(self) -> ClockType:
        """Clock type this time point belongs to."""
        return self._clock_type

    def seconds_nanoseconds(self) -> tuple[int, int]:
        """Whole seconds and the remaining nanoseconds."""
        return divmod(self._ns, 1_000_000_000)

    def to_msg(self) -> Any:
        """``builtin_interfaces/msg/Time`` of this time point."""
        from builtin_interfaces.msg import Time as TimeMsg

        sec, nanosec = self.seconds_nanoseconds()
        return TimeMsg(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg: Any, clock_type: ClockType = ClockType.ROS_TIME) -> Time:
        """Time point of a ``builtin_interfaces/msg/Time``."""
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)

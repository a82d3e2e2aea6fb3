"""Test double of ``rclpy.qos``: the profile fields and policies the nodes set."""

from __future__ import annotations

from enum import IntEnum
from typing import Any


class HistoryPolicy(IntEnum):
    """History policy, values as in rmw."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class ReliabilityPolicy(IntEnum):
    """Reliability policy, values as in rmw."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(IntEnum):
    """Durability policy, values as in rmw."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class QoSProfile:
    """QoS profile; like rclpy, history or depth is required and defaults are rmw's default."""

    def __init__(self, **kwargs: Any) -> None:
        allowed = {'history', 'depth', 'reliability', 'durability'}
        unknown = set(kwargs) - allowed
        if unknown:
            msg = f'Invalid arguments passed to constructor: {sorted(unknown)}'
            raise AssertionError(msg)
        if 'history' not in kwargs and 'depth' not in kwargs:
            msg = 'Invalid QoSProfile: History and/or depth settings are required.'
            raise ValueError(msg)
        self.history = HistoryPolicy(kwargs.get('history', HistoryPolicy.KEEP_LAST))
        if self.history == HistoryPolicy.KEEP_LAST and 'depth' not in kwargs:
            msg = 'Invalid QoSProfile: History set to KEEP_LAST without a depth setting.'
            raise ValueError(msg)
        self.depth = int(kwargs.get('depth', 10))
        self.reliability = ReliabilityPolicy(kwargs.get('reliability', ReliabilityPolicy.RELIABLE))
        self.durability = DurabilityPolicy(kwargs.get('durability', DurabilityPolicy.VOLATILE))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, QoSProfile):
            return False
        return (self.history, self.depth, self.reliability, self.durability) == (
            other.history,
            other.depth,
            other.reliability,
            other.durability,
        )

    def __repr__(self) -> str:
        return (
            f'QoSProfile(history={self.history.name}, depth={self.depth}, '
            f'reliability={self.reliability.name}, durability={self.durability.name})'
        )

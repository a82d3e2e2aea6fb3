"""Test double of ``rclpy.publisher``."""

from __future__ import annotations

from typing import Any

import ros_double

from rclpy.qos import QoSProfile, ReliabilityPolicy


class Publisher:
    """Publisher on a resolved topic; messages go to every compatible subscription's queue."""

    def __init__(self, msg_type: Any, topic: str, qos_profile: QoSProfile) -> None:
        self.msg_type = msg_type
        self.topic = topic
        self.qos_profile = qos_profile

    @property
    def topic_name(self) -> str:
        """Fully qualified topic name."""
        return self.topic

    def get_subscription_count(self) -> int:
        """Subscriptions matched: the compatible ones on the topic in the fake graph."""
        return sum(sub.topic_name == self.topic and _compatible(self.qos_profile, sub.qos_profile)
                   for sub in ros_double.graph().subscriptions)

    def publish(self, msg: Any) -> None:
        """Send ``msg``; TypeError unless it is an instance of the publisher's type."""
        if not isinstance(msg, self.msg_type):
            text = f'Expected {self.msg_type}, got {type(msg)}'
            raise TypeError(text)
        ros_double.graph().sent.append((self.topic, msg))
        for sub in ros_double.graph().subscriptions:
            if sub.topic_name == self.topic and _compatible(self.qos_profile, sub.qos_profile):
                sub._enqueue(msg)


def _compatible(offered: QoSProfile, requested: QoSProfile) -> bool:
    # A best-effort writer never matches a reliable reader (DDS request/offer rule).
    return not (
        offered.reliability == ReliabilityPolicy.BEST_EFFORT
        and requested.reliability == ReliabilityPolicy.RELIABLE
    )

"""Test double of ``rclpy.subscription``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import ros_double

from rclpy.qos import QoSProfile


class Subscription:
    """Subscription with a keep-last queue that the fake executor drains."""

    def __init__(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos_profile: QoSProfile
    ) -> None:
        self.msg_type = msg_type
        self.topic = topic
        self.callback = callback
        self.qos_profile = qos_profile
        self._queue = ros_double.new_queue(qos_profile.depth)

    @property
    def topic_name(self) -> str:
        """Fully qualified topic name."""
        return self.topic

    def get_publisher_count(self) -> int:
        """Publishers matched: those on the topic in the fake graph (QoS not compared)."""
        return sum(pub.topic_name == self.topic for pub in ros_double.graph().publishers)

    def _enqueue(self, msg: Any) -> None:
        """Queue ``msg`` (the oldest is dropped when the queue is full)."""
        if not isinstance(msg, self.msg_type):
            text = f'{self.topic}: expected {self.msg_type}, got {type(msg)}'
            raise TypeError(text)
        self._queue.append(msg)

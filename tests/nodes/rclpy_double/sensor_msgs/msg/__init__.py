"""Test double of ``sensor_msgs.msg``: rosbags' Jazzy typestore classes."""

from typing import Any

from ros_double_types import message_class


def __getattr__(name: str) -> Any:
    return message_class('sensor_msgs', name)

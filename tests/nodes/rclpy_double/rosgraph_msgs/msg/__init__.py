"""Test double of ``rosgraph_msgs.msg``: rosbags' Jazzy typestore classes."""

from typing import Any

from ros_double_types import message_class


def __getattr__(name: str) -> Any:
    return message_class('rosgraph_msgs', name)

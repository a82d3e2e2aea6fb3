"""Message classes of the double's message packages: rosbags' ROS 2 Jazzy typestore."""

from __future__ import annotations

from functools import cache
from typing import Any

from rosbags.typesys import Stores, get_typestore


@cache
def _typestore() -> Any:
    return get_typestore(Stores.ROS2_JAZZY)


def message_class(package: str, name: str) -> Any:
    """Class of ``<package>/msg/<name>``; AttributeError if Jazzy has no such message."""
    try:
        return _typestore().types[f'{package}/msg/{name}']
    except KeyError:
        msg = f'module {package}.msg has no message {name!r}'
        raise AttributeError(msg) from None

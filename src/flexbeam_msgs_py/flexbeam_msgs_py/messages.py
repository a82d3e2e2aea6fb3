"""Message classes and CDR (de)serialisation: ROS 2's when available, else rosbags'.

With ``rclpy`` importable the classes are rosidl's, else those of rosbags' Jazzy typestore
(the same field names, so the conversions have one code path). What differs is confined here:
how a float64[] or uint8[] field is built (``array.array`` or numpy) and which library writes
the (same) CDR bytes. Bags use rosbags' classes (:func:`rosbags_class`), on ROS too.
``FLEXBEAM_MESSAGES=rosbags`` forces the rosbags classes on a ROS machine.
"""

import array
from collections.abc import Sequence
from functools import cache
import importlib
import importlib.util
import os
import struct
from typing import Any

import numpy as np
import numpy.typing as npt

from flexbeam_msgs_py.errors import FlexbeamError, MessageError


@cache
def typestore() -> Any:
    """Return rosbags' ROS 2 Jazzy typestore (message definitions, hashes, CDR)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise FlexbeamError("message classes need ROS 2 (rclpy) or rosbags: pip install "
                            "'flexbeam[bag]'") from None
    return get_typestore(Stores.ROS2_JAZZY)


@cache
def message_class(type_name: str) -> Any:
    """Return the class of a message type such as ``sensor_msgs/msg/JointState``."""
    if (os.environ.get('FLEXBEAM_MESSAGES', '') != 'rosbags'
            and importlib.util.find_spec('rclpy') is not None):
        package, _, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), name)
    return rosbags_class(type_name)


def rosbags_class(type_name: str) -> Any:
    """Return rosbags' (Jazzy typestore) class of a message type, with or without ROS."""
    try:
        return typestore().types[type_name]
    except KeyError:
        raise MessageError(f'unknown message type {type_name!r}') from None


def _is_rosbags(obj: Any) -> bool:
    # rosbags' generated dataclasses carry the type name as a class variable.
    return hasattr(obj, '__msgtype__')


def float64_array(cls: Any, values: npt.ArrayLike) -> Any:
    """Return ``values`` as a float64[] field value for messages of class ``cls``."""
    data = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    return data if _is_rosbags(cls) else array.array('d', data.tobytes())


def uint8_array(cls: Any, data: bytes) -> Any:
    """Return ``data`` as a uint8[] field value for messages of class ``cls``."""
    return np.frombuffer(data, dtype=np.uint8) if _is_rosbags(cls) else array.array('B', data)


def as_float64(field: Sequence[float] | npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Return a float64[] field (numpy array, ``array.array`` or list) as a numpy array."""
    return np.asarray(field, dtype=np.float64)


def serialize(msg: Any, type_name: str) -> bytes:
    """Serialise ``msg`` of ``type_name`` to CDR bytes (with the 4-byte encapsulation header)."""
    if _is_rosbags(msg):
        return bytes(typestore().serialize_cdr(msg, type_name))
    from rclpy.serialization import serialize_message

    return bytes(serialize_message(msg))


def deserialize(data: bytes | memoryview, type_name: str, store: Any = None) -> Any:
    """Deserialise CDR bytes into a rosbags message of ``type_name`` (a bag's; on ROS too).

    ``store`` is the rosbags typestore to use (default :func:`typestore`).
    """
    try:
        return (store or typestore()).deserialize_cdr(data, type_name)
    except _decode_errors() as err:
        raise MessageError(f'cannot deserialise {type_name}: {err}') from err


@cache
def _decode_errors() -> tuple[type[Exception], ...]:
    """Exceptions that garbled CDR bytes raise (rosbags adds SerdeError and struct.error)."""
    errors: tuple[type[Exception], ...] = (ValueError, IndexError, UnicodeDecodeError,
                                           AssertionError, struct.error)
    try:
        from rosbags.serde import SerdeError
    except ImportError:
        return errors
    return (*errors, SerdeError)

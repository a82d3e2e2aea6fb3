"""Direct little-endian CDR packing of the full-rate messages, without message objects.

The embedded loop writes a ``sensor_msgs/JointState``, a ``std_msgs/Float64MultiArray`` and a
``rosgraph_msgs/Clock`` every control period. rosbags' generic serialiser walks the message
definition for each (≈ 13 µs for a JointState here); these packers write the same bytes with
one ``struct`` call per field group (docs/performance.md). The layout is plain CDR (XCDR1,
little endian, ros2-notes section 4): a 4-byte encapsulation header ``00 01 00 00``, then
every primitive aligned to its size counted from the end of that header; a string is a uint32
length including the terminating NUL, then the bytes and the NUL; a sequence is a uint32 count,
then its elements. ``tests/msgs/test_cdr.py`` checks byte identity with rosbags'
``serialize_cdr`` for arbitrary values.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
import struct
from typing import Any

import numpy as np
import numpy.typing as npt

_HEADER = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class _Writer:
    # Payload offsets count from the end of the encapsulation header (CDR alignment origin).
    __slots__ = ('parts', 'size')

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER]
        self.size = 0

    def _align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self.parts.append(b'\x00' * pad)
            self.size += pad

    def raw(self, data: bytes, alignment: int) -> None:
        self._align(alignment)
        self.parts.append(data)
        self.size += len(data)

    def string(self, text: str) -> None:
        encoded = text.encode()
        self.raw(_U32.pack(len(encoded) + 1), 4)
        self.parts.append(encoded + b'\x00')
        self.size += len(encoded) + 1

    def float64_sequence(self, values: npt.ArrayLike) -> None:
        data = np.ascontiguousarray(values, dtype='<f8').reshape(-1)
        self.raw(_U32.pack(data.size), 4)
        if data.size:
            self.raw(data.tobytes(), 8)

    def getvalue(self) -> bytes:
        return b''.join(self.parts)


@lru_cache(maxsize=64)
def _joint_state_layout(frame_id: str, names: tuple[str, ...],
                        sizes: tuple[int, int, int]) -> tuple[bytes, tuple[bytes, ...]]:
    # Everything but the stamp and the doubles is fixed by the names and the array sizes:
    # the bytes between stamp and position data, and before velocity and effort data.
    w = _Writer()
    w.raw(b'\x00' * 8, 4)
    w.string(frame_id)
    w.raw(_U32.pack(len(names)), 4)
    for name in names:
        w.string(name)
    gaps = []
    for size in sizes:
        start = len(w.parts)
        w.raw(_U32.pack(size), 4)
        if size:
            w.raw(b'\x00' * (8 * size), 8)
            del w.parts[-1]  # the doubles themselves are written per message
        gaps.append(b''.join(w.parts[start:]))
        del w.parts[start:]
    return b''.join(w.parts[2:]), tuple(gaps)


def joint_state_cdr(sec: int, nanosec: int, frame_id: str, names: Sequence[str],
                    position: npt.ArrayLike, velocity: npt.ArrayLike,
                    effort: npt.ArrayLike) -> bytes:
    """
    CDR bytes of a ``sensor_msgs/msg/JointState``.

    Parameters
    ----------
    sec, nanosec : int
        header.stamp (builtin_interfaces/Time) [s], [ns].
    frame_id : str
        header.frame_id.
    names : sequence of str
        Joint names.
    position, velocity, effort : array_like
        θ [rad], θ̇ [rad/s], τ [N m] (any length, empty allowed).

    Returns
    -------
    bytes
        Serialised message with the encapsulation header.
    """
    arrays = [np.ascontiguousarray(a, dtype='<f8').reshape(-1)
              for a in (position, velocity, effort)]
    mid, gaps = _joint_state_layout(frame_id, tuple(names), tuple(a.size for a in arrays))
    return b''.join((_HEADER, _STAMP.pack(sec, nanosec), mid, gaps[0], arrays[0].tobytes(),
                     gaps[1], arrays[1].tobytes(), gaps[2], arrays[2].tobytes()))


def float64_multi_array_cdr(data: npt.ArrayLike,
                            dims: Sequence[tuple[str, int, int]] = (),
                            data_offset: int = 0) -> bytes:
    """
    CDR bytes of a ``std_msgs/msg/Float64MultiArray`` (e.g. the effort command τ [N m]).

    Parameters
    ----------
    data : array_like
        The values.
    dims : sequence of (label, size, stride)
        layout.dim (MultiArrayDimension); empty for a plain vector.
    data_offset : int
        layout.data_offset.

    Returns
    -------
    bytes
        Serialised message with the encapsulation header.
    """
    w = _Writer()
    w.raw(_U32.pack(len(dims)), 4)
    for label, size, stride in dims:
        w.string(label)
        w.raw(struct.pack('<II', size, stride), 4)
    w.raw(_U32.pack(data_offset), 4)
    w.float64_sequence(data)
    return w.getvalue()


def clock_cdr(sec: int, nanosec: int) -> bytes:
    """CDR bytes of a ``rosgraph_msgs/msg/Clock`` at (sec [s], nanosec [ns])."""
    return _HEADER + _STAMP.pack(sec, nanosec)


def _stamp(stamp: Any) -> tuple[int, int]:
    return int(stamp.sec), int(stamp.nanosec)


def pack_message(msg: Any, type_name: str) -> bytes | None:
    """
    Pack a message object of one of the full-rate types directly, else return None.

    Parameters
    ----------
    msg : message
        A JointState, Float64MultiArray or Clock (rosbags or rosidl class).
    type_name : str
        Its type name, e.g. ``sensor_msgs/msg/JointState``.

    Returns
    -------
    bytes or None
        The CDR bytes, or None for any other type (the caller uses the generic serialiser).
    """
    if type_name == 'sensor_msgs/msg/JointState':
        return joint_state_cdr(*_stamp(msg.header.stamp), msg.header.frame_id, msg.name,
                               msg.position, msg.velocity, msg.effort)
    if type_name == 'std_msgs/msg/Float64MultiArray':
        dims = [(d.label, int(d.size), int(d.stride)) for d in msg.layout.dim]
        return float64_multi_array_cdr(msg.data, dims, int(msg.layout.data_offset))
    if type_name == 'rosgraph_msgs/msg/Clock':
        return clock_cdr(*_stamp(msg.clock))
    return None

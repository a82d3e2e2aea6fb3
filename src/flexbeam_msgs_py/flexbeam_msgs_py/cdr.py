"""Direct little-endian CDR packing and parsing of the contract's messages, without objects.

The embedded loop writes a ``sensor_msgs/JointState``, a ``std_msgs/Float64MultiArray`` and a
``rosgraph_msgs/Clock`` every control period, and the field topics (``PointCloud2``,
``PointStamped``, ``WrenchStamped``) at the field rate. rosbags' generic serialiser walks the
message definition for each (≈ 13 µs for a JointState here); these packers write the same bytes
with one ``struct`` call per field group (docs/performance.md). The layout is plain CDR (XCDR1,
little endian, ros2-notes section 4): a 4-byte encapsulation header ``00 01 00 00``, then
every primitive aligned to its size counted from the end of that header; a string is a uint32
length including the terminating NUL, then the bytes and the NUL; a sequence is a uint32 count,
then its elements. ``tests/msgs/test_cdr.py`` checks byte identity with rosbags'
``serialize_cdr`` for arbitrary values.

The other direction: :func:`parse_joint_state` reads one JointState, and the ``*_columns``
functions read many messages of one topic at once. A recorded topic holds messages of one
layout (same names, frame and array sizes: the same length and the same bytes outside the
stamps and values), so the values are columns of one ``(messages, bytes)`` array, read with
numpy views instead of one message object each. They return None when the messages do not
share one layout (or are not little-endian plain CDR); the caller then decodes them one by one
with the generic deserialiser, which also names what is wrong with a bad message. The messages
are a sequence of bytes, or already the rows of one (messages, bytes) uint8 array
(:data:`Messages`; ``flexbeam_msgs_py.mcap_read.TopicMessages.rows``), which skips making one
bytes object per message and joining them again.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
import struct
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

_HEADER = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_F64X3 = struct.Struct('<3d')
_F64X6 = struct.Struct('<6d')
#: A PointField of a PointCloud2: (name, offset [bytes], datatype constant, count).
PointFieldSpec = tuple[str, int, int, int]
#: Many CDR messages of one topic: one bytes object each, or the rows of a 2-D uint8 array.
Messages = Sequence[bytes | memoryview] | npt.NDArray[np.uint8]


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


@lru_cache(maxsize=16)
def _plain_multi_array_prefix(count: int) -> bytes:
    # Header, no dims, data_offset 0, the count, and the padding before the first double.
    w = _Writer()
    w.raw(_U32.pack(0), 4)
    w.raw(_U32.pack(0), 4)
    w.raw(_U32.pack(count), 4)
    if count:
        w.raw(b'', 8)
    return w.getvalue()


def joint_state_values_cdr(sec: int, nanosec: int, frame_id: str, names: Sequence[str],
                           sizes: tuple[int, int, int], values: bytes) -> bytes:
    """
    :func:`joint_state_cdr` with the doubles given as one little-endian block.

    Parameters
    ----------
    sec, nanosec, frame_id, names
        As :func:`joint_state_cdr`.
    sizes : (int, int, int)
        Lengths of position, velocity and effort.
    values : bytes
        Their float64 values one after the other ('<f8', 8 · sum(sizes) bytes), e.g. the
        ``tobytes()`` of a (fields, joints) array.
    """
    mid, gaps = _joint_state_layout(frame_id, tuple(names), sizes)
    a, b = 8 * sizes[0], 8 * (sizes[0] + sizes[1])
    return b''.join((_HEADER, _STAMP.pack(sec, nanosec), mid, gaps[0], values[:a], gaps[1],
                     values[a:b], gaps[2], values[b:]))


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
    if not dims and data_offset == 0:
        # The effort command's layout: only the count (and its padding) depend on the data.
        values = np.ascontiguousarray(data, dtype='<f8').reshape(-1)
        return _plain_multi_array_prefix(values.size) + values.tobytes()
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


def _stamped_prefix(sec: int, nanosec: int, frame_id: str) -> _Writer:
    # std_msgs/Header: builtin_interfaces/Time stamp, then string frame_id.
    w = _Writer()
    w.raw(_STAMP.pack(sec, nanosec), 4)
    w.string(frame_id)
    return w


def point_stamped_cdr(sec: int, nanosec: int, frame_id: str, x: float, y: float,
                      z: float) -> bytes:
    """
    CDR bytes of a ``geometry_msgs/msg/PointStamped`` (the tip (l, u(t,l), 0) [m]).

    Parameters
    ----------
    sec, nanosec : int
        header.stamp [s], [ns].
    frame_id : str
        header.frame_id.
    x, y, z : float
        point [m].
    """
    w = _stamped_prefix(sec, nanosec, frame_id)
    w.raw(_F64X3.pack(x, y, z), 8)
    return w.getvalue()


def wrench_stamped_cdr(sec: int, nanosec: int, frame_id: str,
                       force: Sequence[float], torque: Sequence[float]) -> bytes:
    """
    CDR bytes of a ``geometry_msgs/msg/WrenchStamped`` (root shear [N] and moment [N m]).

    Parameters
    ----------
    sec, nanosec : int
        header.stamp [s], [ns].
    frame_id : str
        header.frame_id.
    force, torque : sequence of 3 float
        wrench.force [N], wrench.torque [N m].
    """
    w = _stamped_prefix(sec, nanosec, frame_id)
    w.raw(_F64X6.pack(*force, *torque), 8)
    return w.getvalue()


@lru_cache(maxsize=64)
def _cloud_layout(frame_id: str, height: int, width: int, fields: tuple[PointFieldSpec, ...],
                  is_bigendian: bool, point_step: int, row_step: int, size: int) -> bytes:
    # Everything between the stamp and the point data (fixed by the cloud's layout).
    w = _Writer()
    w.raw(b'\x00' * 8, 4)
    w.string(frame_id)
    w.raw(struct.pack('<II', height, width), 4)
    w.raw(_U32.pack(len(fields)), 4)
    for name, offset, datatype, count in fields:
        w.string(name)
        w.raw(_U32.pack(offset), 4)
        w.raw(struct.pack('<B', datatype), 1)
        w.raw(_U32.pack(count), 4)
    w.raw(struct.pack('<?', is_bigendian), 1)
    w.raw(struct.pack('<II', point_step, row_step), 4)
    w.raw(_U32.pack(size), 4)
    return b''.join(w.parts[2:])


def point_cloud2_cdr(sec: int, nanosec: int, frame_id: str, height: int, width: int,
                     fields: Sequence[PointFieldSpec], is_bigendian: bool, point_step: int,
                     row_step: int, data: bytes, is_dense: bool) -> bytes:
    """
    CDR bytes of a ``sensor_msgs/msg/PointCloud2`` (the beam field u(t, r_k) [m]).

    Parameters
    ----------
    sec, nanosec : int
        header.stamp [s], [ns].
    frame_id : str
        header.frame_id.
    height, width : int
        Cloud size [points].
    fields : sequence of (name, offset, datatype, count)
        The PointFields.
    is_bigendian : bool
        Byte order of ``data``.
    point_step, row_step : int
        Bytes per point and per row.
    data : bytes
        The points.
    is_dense : bool
        No invalid points.
    """
    mid = _cloud_layout(frame_id, height, width, tuple(fields), is_bigendian, point_step,
                        row_step, len(data))
    # uint8[] needs no alignment; the final bool follows the data directly.
    return b''.join((_HEADER, _STAMP.pack(sec, nanosec), mid, data,
                     b'\x01' if is_dense else b'\x00'))


class PointCloud2Fields(NamedTuple):
    """The fields of one ``sensor_msgs/msg/PointCloud2`` (data is a uint8 view)."""

    sec: int
    nanosec: int
    frame_id: str
    height: int
    width: int
    fields: tuple[PointFieldSpec, ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: npt.NDArray[np.uint8]
    is_dense: bool


def parse_point_cloud2(data: bytes | memoryview) -> PointCloud2Fields | None:
    """
    Read a ``sensor_msgs/msg/PointCloud2`` from CDR bytes without a message object.

    The fields read are packed again with :func:`point_cloud2_cdr` (byte-identical to rosbags'
    serialiser, tests/msgs/test_cdr.py) and must give ``data`` back exactly, so what this
    returns is what the generic deserialiser would. It spares a process rosbags' type store
    (≈ 0.1 s to build) when a beam topic is read in bulk.

    Returns
    -------
    PointCloud2Fields or None
        None when the bytes are not exactly one little-endian plain-CDR PointCloud2 as the
        packer writes it (trailing padding included): the generic deserialiser then reads it,
        or says why it cannot.
    """
    if bytes(data[:4]) != _HEADER:
        return None
    reader = _Reader(data)
    try:
        sec, nanosec = _STAMP.unpack_from(data, reader.take(8, 4))
        frame_id = reader.string()
        height, width = reader.u32(), reader.u32()
        fields = []
        for _ in range(reader.u32()):
            name = reader.string()
            offset = reader.u32()
            datatype = data[reader.take(1, 1)]
            fields.append((name, offset, datatype, reader.u32()))
        is_bigendian = data[reader.take(1, 1)]
        point_step, row_step = reader.u32(), reader.u32()
        size = reader.u32()
        start = reader.take(size, 1)
        is_dense = data[reader.take(1, 1)]
    except (_TruncatedError, UnicodeDecodeError):
        return None
    if is_bigendian > 1 or is_dense > 1:
        return None
    points = np.frombuffer(data, dtype=np.uint8, count=size, offset=start)
    parsed = PointCloud2Fields(sec, nanosec, frame_id, height, width, tuple(fields),
                               bool(is_bigendian), point_step, row_step, points, bool(is_dense))
    packed = point_cloud2_cdr(sec, nanosec, frame_id, height, width, parsed.fields,
                              parsed.is_bigendian, point_step, row_step, points.tobytes(),
                              parsed.is_dense)
    return parsed if packed == bytes(data) else None


class JointStateFields(NamedTuple):
    """The fields of one ``sensor_msgs/msg/JointState`` (arrays are read-only views)."""

    sec: int
    nanosec: int
    frame_id: str
    names: tuple[str, ...]
    position: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    effort: npt.NDArray[np.float64]


class _TruncatedError(Exception):
    """The bytes end before the message does (or a string lacks its NUL)."""


class _Reader:
    # Walks a little-endian CDR payload; alignment counts from the end of the header.
    __slots__ = ('data', 'pos')

    def __init__(self, data: bytes | memoryview) -> None:
        self.data = data
        self.pos = 0

    def take(self, n: int, alignment: int) -> int:
        # Absolute offset of the next n bytes (after alignment padding).
        start = self.pos + (-self.pos % alignment)
        end = start + n
        if end + 4 > len(self.data):
            raise _TruncatedError
        self.pos = end
        return start + 4

    def u32(self) -> int:
        value: int = _U32.unpack_from(self.data, self.take(4, 4))[0]
        return value

    def string(self) -> str:
        size = self.u32()
        start = self.take(size, 1)
        if size == 0 or self.data[start + size - 1] != 0:
            raise _TruncatedError
        return bytes(self.data[start:start + size - 1]).decode()

    def float64s(self) -> tuple[int, int]:
        count = self.u32()
        return (self.take(8 * count, 8) if count else self.pos + 4), count

    def complete(self) -> bool:
        # rosbags accepts up to 3 bytes of trailing padding and nothing more.
        return self.pos + 4 + 3 >= len(self.data)


_JointStateLayout = tuple[str, tuple[str, ...], list[tuple[int, int]]]


def _joint_state_offsets(data: bytes | memoryview) -> _JointStateLayout | None:
    # (frame_id, names, [(offset, count)] of position, velocity, effort); None if unreadable.
    if bytes(data[:4]) != _HEADER:
        return None
    reader = _Reader(data)
    try:
        reader.take(8, 4)
        frame_id = reader.string()
        names = tuple(reader.string() for _ in range(reader.u32()))
        arrays = [reader.float64s() for _ in range(3)]
    except (_TruncatedError, UnicodeDecodeError):
        return None
    if not reader.complete():
        return None
    return frame_id, names, arrays


# Layouts of the JointStates read so far, by message length, with the bytes that fix them
# (frame, names, array counts): a topic repeats one layout, so a message whose bytes there
# equal the cached ones has the cached offsets, and only the first one is walked field by field.
_READ_LAYOUTS: dict[int, tuple[tuple[tuple[int, int, bytes], ...], _JointStateLayout]] = {}
_MAX_READ_LAYOUTS = 64


def _cached_joint_state_offsets(data: bytes | memoryview) -> _JointStateLayout | None:
    size = len(data)
    cached = _READ_LAYOUTS.get(size)
    if cached is not None:
        checks, known = cached
        for start, end, fixed in checks:  # a plain loop: all(generator) costs more here
            if data[start:end] != fixed:
                break
        else:
            return known
    layout = _joint_state_offsets(data)
    if layout is not None and (size in _READ_LAYOUTS or len(_READ_LAYOUTS) < _MAX_READ_LAYOUTS):
        # Everything but the stamp (bytes 4-12) and the doubles is fixed by the layout.
        bounds = [12]
        for offset, count in layout[2]:
            bounds += [offset, offset + 8 * count]
        bounds.append(size)
        checks = tuple((start, end, bytes(data[start:end]))
                       for start, end in zip(bounds[::2], bounds[1::2], strict=True))
        _READ_LAYOUTS[size] = (checks, layout)
    return layout


def parse_joint_state(data: bytes | memoryview) -> JointStateFields | None:
    """
    Read a ``sensor_msgs/msg/JointState`` from CDR bytes without a message object.

    Parameters
    ----------
    data : bytes
        Serialised message with the encapsulation header.

    Returns
    -------
    JointStateFields or None
        The fields (θ [rad], θ̇ [rad/s], τ [N m] as float64 views of ``data``); None when the
        bytes are not a complete little-endian JointState (the generic deserialiser then says
        why).
    """
    layout = _cached_joint_state_offsets(data)
    if layout is None:
        return None
    frame_id, names, arrays = layout
    sec, nanosec = _STAMP.unpack_from(data, 4)
    position, velocity, effort = (np.frombuffer(data, dtype='<f8', count=count, offset=offset)
                                  for offset, count in arrays)
    return JointStateFields(sec, nanosec, frame_id, names, position, velocity, effort)


def parse_joint_state_block(
    data: bytes | memoryview,
) -> tuple[int, int, tuple[str, ...], npt.NDArray[np.float64]] | None:
    """
    Read a JointState whose position, velocity and effort all have one value per name.

    Returns
    -------
    tuple or None
        (sec, nanosec, names, values) with values the (3, joints) float64 view of the three
        arrays (they lie 8 · joints + 8 bytes apart: the doubles, then the next count and its
        padding); None for any other JointState (use :func:`parse_joint_state`).
    """
    layout = _cached_joint_state_offsets(data)
    if layout is None:
        return None
    _, names, arrays = layout
    n = len(names)
    if n == 0 or arrays[0][1] != n or arrays[1][1] != n or arrays[2][1] != n:
        return None
    sec, nanosec = _STAMP.unpack_from(data, 4)
    values: npt.NDArray[np.float64] = np.ndarray((3, n), dtype='<f8', buffer=data,
                                                  offset=arrays[0][0], strides=(8 * n + 8, 8))
    return sec, nanosec, names, values


class JointStateColumns(NamedTuple):
    """Many JointStates of one layout: one row per message."""

    stamp_ns: npt.NDArray[np.int64]
    frame_id: str
    names: tuple[str, ...]
    position: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    effort: npt.NDArray[np.float64]


def first_message(messages: Messages) -> bytes | memoryview:
    """Return the first of ``messages`` (at least one) as bytes (a row of an array copied)."""
    first: bytes | memoryview = (messages[0].tobytes() if isinstance(messages, np.ndarray)
                                 else messages[0])
    return first


def message_list(messages: Messages) -> list[bytes | memoryview]:
    """Return ``messages`` as a list of bytes objects (an array's rows copied)."""
    if isinstance(messages, np.ndarray):
        data = messages.tobytes()
        size = messages.shape[1] if messages.ndim == 2 else 0
        return [data[k:k + size] for k in range(0, size * len(messages), size)]
    return list(messages)


def uniform_rows(messages: Messages,
                 variable: Sequence[tuple[int, int]]) -> npt.NDArray[np.uint8] | None:
    """
    Return the messages as rows of one uint8 array if they share one layout, else None.

    Parameters
    ----------
    messages : sequence of bytes, or numpy.ndarray of uint8, shape (K, L)
        CDR messages, at least one; an array is taken as the rows (row k is message k).
    variable : sequence of (offset, size)
        Byte ranges that may differ between messages (stamps, values); every other byte
        must equal the first message's, and every message must have its length.

    Raises
    ------
    ValueError
        ``messages`` is an array that is not 2-D uint8.
    """
    if isinstance(messages, np.ndarray):
        if messages.ndim != 2 or messages.dtype != np.uint8:
            msg = f'message rows must be a 2-D uint8 array, got {messages.ndim}-D {messages.dtype}'
            raise ValueError(msg)
        rows = np.ascontiguousarray(messages)
        size = rows.shape[1]
    else:
        size = len(messages[0])
        if any(len(m) != size for m in messages):
            return None
        rows = np.frombuffer(b''.join(messages), dtype=np.uint8).reshape(len(messages), size)
    # The fixed bytes range by range: slices instead of a boolean mask (no gathered copy).
    start = 0
    for offset, length in [*sorted(variable), (size, 0)]:
        if offset > start and not _same_rows(rows[:, start:offset]):
            return None
        start = max(start, offset + length)
    return rows


def _same_rows(block: npt.NDArray[np.uint8]) -> bool:
    # Whether every row of block equals its first, compared as the widest unsigned integers
    # its width allows (a view: 8 bytes at a time is 2-3x the byte-wise comparison).
    width = block.shape[1]
    item = next(n for n in (8, 4, 2, 1) if width % n == 0)
    words = block.view(f'<u{item}')
    return bool((words == words[0]).all())


def rows_all(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Return ``mask.all(axis=1)`` of a (K, n) boolean array, quickly for short rows.

    numpy reduces the short rows of a C-ordered array one inner loop per row (≈ 20 ns a row:
    0.2 ms for 10 k rows of 3 values); a Fortran-ordered copy runs down the columns instead,
    ≈ 10x faster for n = 3 and 3x for n = 21 (numpy 2.4).
    """
    out: npt.NDArray[np.bool_] = np.all(np.asfortranarray(mask), axis=1)
    return out


def finite_rows(*arrays: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Rows k where every value of every (K, n) array is finite (n = 0: every row)."""
    finite = rows_all(np.isfinite(arrays[0]))
    for values in arrays[1:]:
        finite &= rows_all(np.isfinite(values))
    return finite


def _column(rows: npt.NDArray[np.uint8], offset: int, dtype: str,
            count: int = 1) -> npt.NDArray[Any]:
    width = np.dtype(dtype).itemsize * count
    block = np.ascontiguousarray(rows[:, offset:offset + width])
    return block.view(dtype).reshape(rows.shape[0], count)


def stamps_ns(rows: npt.NDArray[np.uint8]) -> npt.NDArray[np.int64]:
    """header.stamp [ns] of rows of stamped messages (:func:`uniform_rows`)."""
    # Views of the two fields, converted once in the arithmetic (no contiguous copy first).
    rows = np.ascontiguousarray(rows)
    sec = rows[:, 4:8].view('<i4')[:, 0].astype(np.int64)
    nanosec = rows[:, 8:12].view('<u4')[:, 0]
    stamps: npt.NDArray[np.int64] = sec * 1_000_000_000 + nanosec
    return stamps


def joint_state_columns(messages: Messages) -> JointStateColumns | None:
    """
    Read many ``sensor_msgs/msg/JointState`` of one layout at once (module docstring).

    Parameters
    ----------
    messages : sequence of bytes, or numpy.ndarray of uint8, shape (K, L)
        CDR messages of one topic, at least one (an array: the rows, :func:`uniform_rows`).

    Returns
    -------
    JointStateColumns or None
        Stamps [ns], frame, names and the (messages, joints) arrays θ [rad], θ̇ [rad/s],
        τ [N m]; None when the messages do not share one layout.
    """
    layout = _joint_state_offsets(first_message(messages))
    if layout is None:
        return None
    frame_id, names, arrays = layout
    rows = uniform_rows(messages, [(4, 8)] + [(o, 8 * c) for o, c in arrays])
    if rows is None:
        return None
    position, velocity, effort = (_column(rows, o, '<f8', c) for o, c in arrays)
    return JointStateColumns(stamps_ns(rows), frame_id, names, position, velocity, effort)


def float64_multi_array_columns(messages: Messages) -> npt.NDArray[np.float64] | None:
    """
    Read the data of many ``std_msgs/msg/Float64MultiArray`` of one layout (e.g. τ [N m]).

    Parameters
    ----------
    messages : sequence of bytes, or numpy.ndarray of uint8, shape (K, L)
        CDR messages of one topic, at least one (an array: the rows, :func:`uniform_rows`).

    Returns
    -------
    numpy.ndarray or None
        Shape (messages, values); None unless every message has an empty layout (no dims,
        data_offset 0) and the same number of values.
    """
    first = first_message(messages)
    if len(first) < 16 or bytes(first[:12]) != _HEADER + bytes(8):
        return None
    count = _U32.unpack_from(first, 12)[0]
    # The doubles start at payload offset 12 rounded up to 8: absolute 20 (none: 16).
    offset = 20 if count else 16
    if len(first) != offset + 8 * count:
        return None
    rows = uniform_rows(messages, [(offset, 8 * count)])
    if rows is None:
        return None
    values: npt.NDArray[np.float64] = _column(rows, offset, '<f8', count)
    return values


class StampedColumns(NamedTuple):
    """Many fixed-layout stamped messages: stamps [ns], frame and the float64 values."""

    stamp_ns: npt.NDArray[np.int64]
    frame_id: str
    values: npt.NDArray[np.float64]


def _stamped_values_columns(messages: Messages, count: int) -> StampedColumns | None:
    # Header, then ``count`` float64 aligned to 8 (PointStamped: 3, WrenchStamped: 6).
    first = first_message(messages)
    if bytes(first[:4]) != _HEADER:
        return None
    reader = _Reader(first)
    try:
        reader.take(8, 4)
        frame_id = reader.string()
        offset = reader.take(8 * count, 8)
    except (_TruncatedError, UnicodeDecodeError):
        return None
    if len(first) != offset + 8 * count:
        return None
    rows = uniform_rows(messages, [(4, 8), (offset, 8 * count)])
    if rows is None:
        return None
    return StampedColumns(stamps_ns(rows), frame_id, _column(rows, offset, '<f8', count))


def point_stamped_columns(messages: Messages) -> StampedColumns | None:
    """Many ``geometry_msgs/msg/PointStamped`` of one frame: (x, y, z) [m] per row, or None."""
    return _stamped_values_columns(messages, 3)


def wrench_stamped_columns(messages: Messages) -> StampedColumns | None:
    """Many ``geometry_msgs/msg/WrenchStamped``: force [N], torque [N m] per row, or None."""
    return _stamped_values_columns(messages, 6)


def _stamp(stamp: Any) -> tuple[int, int]:
    return int(stamp.sec), int(stamp.nanosec)


def pack_message(msg: Any, type_name: str) -> bytes | None:
    """
    Pack a message object of one of the contract's types directly, else return None.

    Parameters
    ----------
    msg : message
        A JointState, Float64MultiArray, Clock, PointStamped, WrenchStamped or PointCloud2
        (rosbags or rosidl class).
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
    if type_name == 'geometry_msgs/msg/PointStamped':
        p = msg.point
        return point_stamped_cdr(*_stamp(msg.header.stamp), msg.header.frame_id,
                                 float(p.x), float(p.y), float(p.z))
    if type_name == 'geometry_msgs/msg/WrenchStamped':
        f, t = msg.wrench.force, msg.wrench.torque
        return wrench_stamped_cdr(*_stamp(msg.header.stamp), msg.header.frame_id,
                                  (float(f.x), float(f.y), float(f.z)),
                                  (float(t.x), float(t.y), float(t.z)))
    if type_name == 'sensor_msgs/msg/PointCloud2':
        fields = [(f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields]
        return point_cloud2_cdr(*_stamp(msg.header.stamp), msg.header.frame_id,
                                int(msg.height), int(msg.width), fields,
                                bool(msg.is_bigendian), int(msg.point_step), int(msg.row_step),
                                np.asarray(msg.data, dtype=np.uint8).tobytes(),
                                bool(msg.is_dense))
    return None


# --- many messages of one layout at once -------------------------------------------------------
#
# A topic's messages share one layout (module docstring), so K of them are K copies of one
# template message with the stamps and the values assigned as fields of a structured numpy
# dtype laid over the bytes: a few numpy assignments instead of K calls. Row k equals the
# single packer's bytes for sample k (tests/msgs/test_cdr_rows.py).

ByteRows = npt.NDArray[np.uint8]
#: A field of a row layout: (name, byte offset, little-endian dtype, count of values; 0 for a
#: scalar field such as the stamp's).
_RowField = tuple[str, int, str, int]


class _RowLayout(NamedTuple):
    template: ByteRows  # shape (1, L): the message with zero stamp and values
    dtype: np.dtype[np.void]  # its fields laid over the L bytes


def _row_layout(template: bytes, fields: Sequence[_RowField]) -> _RowLayout:
    # The stamp (int32 sec, uint32 nanosec) follows the encapsulation header of every
    # stamped message; the other fields are where the caller found them in the template.
    dtype = np.dtype({
        'names': [name for name, _, _, _ in fields],
        'formats': [(kind, (count,)) if count else kind for _, _, kind, count in fields],
        'offsets': [offset for _, offset, _, _ in fields],
        'itemsize': len(template),
    })
    return _RowLayout(np.frombuffer(template, dtype=np.uint8).reshape(1, -1), dtype)


_STAMP_FIELDS: tuple[_RowField, ...] = (('sec', 4, '<i4', 0), ('nanosec', 8, '<u4', 0))


def _fill_rows(layout: _RowLayout, count: int,
               columns: Sequence[tuple[str, npt.ArrayLike]]) -> ByteRows:
    # Copies of the template's bytes (the bytes between the fields included), then the
    # fields assigned through a structured view of the same memory.
    rows: ByteRows = layout.template.repeat(count, axis=0)
    records = rows.view(layout.dtype).reshape(count)
    for name, values in columns:
        records[name] = values
    return rows


@lru_cache(maxsize=64)
def _joint_state_row_layout(frame_id: str, names: tuple[str, ...],
                            sizes: tuple[int, int, int]) -> _RowLayout:
    mid, gaps = _joint_state_layout(frame_id, names, sizes)
    fields = list(_STAMP_FIELDS)
    offset = 12 + len(mid)
    for key, gap, size in zip(('position', 'velocity', 'effort'), gaps, sizes, strict=True):
        offset += len(gap)
        if size:
            fields.append((key, offset, '<f8', size))
        offset += 8 * size
    return _row_layout(joint_state_values_cdr(0, 0, frame_id, names, sizes,
                                              bytes(8 * sum(sizes))), fields)


def joint_state_rows(sec: npt.NDArray[np.int64], nanosec: npt.NDArray[np.int64], frame_id: str,
                     names: Sequence[str],
                     arrays: Sequence[npt.NDArray[np.float64] | None]) -> ByteRows:
    """
    K ``sensor_msgs/msg/JointState`` of one layout as the rows of a uint8 array.

    Parameters
    ----------
    sec, nanosec : ndarray of int, shape (K,)
        header.stamp [s], [ns] (sec within int32, nanosec within uint32).
    frame_id : str
        header.frame_id.
    names : sequence of str
        Joint names (n of them).
    arrays : (position, velocity, effort)
        θ [rad], θ̇ [rad/s], τ [N m], each (K, n), or None for a field empty in every message.

    Returns
    -------
    ndarray, shape (K, L), uint8
        Row k is :func:`joint_state_cdr` of sample k.
    """
    n = len(names)
    position, velocity, effort = arrays
    sizes = (0 if position is None else n, 0 if velocity is None else n,
             0 if effort is None else n)
    layout = _joint_state_row_layout(frame_id, tuple(names), sizes)
    columns: list[tuple[str, npt.ArrayLike]] = [('sec', sec), ('nanosec', nanosec)]
    columns += [(key, values) for key, values, size in zip(('position', 'velocity', 'effort'),
                                                           arrays, sizes, strict=True)
                if values is not None and size]
    return _fill_rows(layout, sec.shape[0], columns)


@lru_cache(maxsize=16)
def _multi_array_row_layout(count: int) -> _RowLayout:
    prefix = _plain_multi_array_prefix(count)
    fields = [('data', len(prefix), '<f8', count)] if count else []
    return _row_layout(prefix + bytes(8 * count), fields)


def float64_multi_array_rows(data: npt.NDArray[np.float64]) -> ByteRows:
    """K plain ``std_msgs/msg/Float64MultiArray`` (no dims, data (K, n)) as uint8 rows."""
    count, n = data.shape
    layout = _multi_array_row_layout(n)
    return _fill_rows(layout, count, [('data', data)] if n else [])


_CLOCK_ROW_LAYOUT = _row_layout(clock_cdr(0, 0), _STAMP_FIELDS)


def clock_rows(sec: npt.NDArray[np.int64], nanosec: npt.NDArray[np.int64]) -> ByteRows:
    """K ``rosgraph_msgs/msg/Clock`` as uint8 rows (K, 12)."""
    return _fill_rows(_CLOCK_ROW_LAYOUT, sec.shape[0], [('sec', sec), ('nanosec', nanosec)])


@lru_cache(maxsize=16)
def _stamped_values_row_layout(frame_id: str, count: int) -> _RowLayout:
    # Header, then ``count`` float64 aligned to 8 (PointStamped: 3, WrenchStamped: 6).
    w = _stamped_prefix(0, 0, frame_id)
    w.raw(bytes(8 * count), 8)
    template = w.getvalue()
    return _row_layout(template, [*_STAMP_FIELDS,
                                  ('values', len(template) - 8 * count, '<f8', count)])


def point_stamped_rows(sec: npt.NDArray[np.int64], nanosec: npt.NDArray[np.int64],
                       frame_id: str, points: npt.NDArray[np.float64]) -> ByteRows:
    """K ``geometry_msgs/msg/PointStamped``, points (K, 3) [m], as uint8 rows."""
    layout = _stamped_values_row_layout(frame_id, 3)
    return _fill_rows(layout, sec.shape[0], [('sec', sec), ('nanosec', nanosec),
                                             ('values', points)])


def wrench_stamped_rows(sec: npt.NDArray[np.int64], nanosec: npt.NDArray[np.int64],
                        frame_id: str, wrenches: npt.NDArray[np.float64]) -> ByteRows:
    """K ``geometry_msgs/msg/WrenchStamped``, (force [N], torque [N m]) (K, 6), as rows."""
    layout = _stamped_values_row_layout(frame_id, 6)
    return _fill_rows(layout, sec.shape[0], [('sec', sec), ('nanosec', nanosec),
                                             ('values', wrenches)])


@lru_cache(maxsize=16)
def _cloud_row_layout(frame_id: str, height: int, width: int,
                      fields: tuple[PointFieldSpec, ...], is_bigendian: bool, point_step: int,
                      row_step: int, size: int, is_dense: bool) -> _RowLayout:
    template = point_cloud2_cdr(0, 0, frame_id, height, width, fields, is_bigendian,
                                point_step, row_step, bytes(size), is_dense)
    start = len(template) - 1 - size  # the points, then the bool is_dense
    points = [('data', start, 'u1', size)] if size else []
    return _row_layout(template, [*_STAMP_FIELDS, *points])


def point_cloud2_rows(sec: npt.NDArray[np.int64], nanosec: npt.NDArray[np.int64],
                      frame_id: str, height: int, width: int, fields: Sequence[PointFieldSpec],
                      is_bigendian: bool, point_step: int, row_step: int, data: ByteRows,
                      is_dense: bool) -> ByteRows:
    """
    K ``sensor_msgs/msg/PointCloud2`` of one layout as uint8 rows (:func:`point_cloud2_cdr`).

    ``data`` holds the points of each message, shape (K, bytes) (uint8, or any array viewed
    as such, e.g. structured points); the other arguments are those of
    :func:`point_cloud2_cdr`, the same for every message.
    """
    count, size = data.shape
    layout = _cloud_row_layout(frame_id, height, width, tuple(fields), is_bigendian,
                               point_step, row_step, size, is_dense)
    points = [('data', data)] if size else []
    return _fill_rows(layout, count, [('sec', sec), ('nanosec', nanosec), *points])

"""CDR bytes of K messages of one topic at once with numpy: for ``flexbeam sil``'s recorder only.

Why it exists (issue 16's 3× rule): the embedded loop records 4.6 messages per 1 ms period.
Built one by one by :mod:`flexbeam_msgs_py.conversions` and serialised by rosbags, they cost
3.1-3.6x the rows with ``Writer.write`` included, and ``flexbeam sil`` with recording ran
2.8-3.4x slower (real-time factor 5-14 against 18-42, target 30; ``python
benchmarks/recording.py``). The nodes do not need it: rclpy serialises their typed messages.

How: the topic's builder makes one message with marker values, serialised by rosbags: the
template. Row k is the template with the stamp and the float64 values (the cloud's points)
of sample k written where the markers are, so it is byte for byte ``serialize_cdr`` of the
builder's message for sample k (``tests/msgs/test_cdr_rows.py``), and the first sample that
is not finite goes to the builder, which raises its MessageError.
"""

from collections.abc import Callable, Sequence
from functools import lru_cache
import math
import struct
from typing import Any

import numpy as np
import numpy.typing as npt

from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import rosbags_class, serialize
from flexbeam_msgs_py.topics import BASE_FRAME, BEAM_FRAME

ByteRows = npt.NDArray[np.uint8]
FloatArray = npt.NDArray[np.float64]

#: header.stamp (or Clock.clock) follows the 4-byte encapsulation header in every type here.
_STAMP_AT = 4
#: Time of the templates [s], whose (sec, nanosec) the template must hold at _STAMP_AT.
_MARK_T = 1234.567890123
_MARK_STAMP = struct.pack('<iI', 1234, 567890123)
#: A template is a message's bytes and where each changing field's bytes start in it.
Template = tuple[bytes, tuple[int, ...]]


def _marks(count: int, salt: int) -> FloatArray:
    # Values whose bytes occur nowhere else in a template: multiples of π (full mantissas),
    # distinct across the markers of one template (``salt``).
    return np.pi * np.arange(1 + 1000 * salt, 1 + 1000 * salt + count, dtype=np.float64)


def _template(msg: Any, type_name: str, marks: Sequence[bytes]) -> Template:
    data = serialize(msg, type_name)
    if data[_STAMP_AT:_STAMP_AT + 8] != _MARK_STAMP and type_name != (
            'std_msgs/msg/Float64MultiArray'):
        raise AssertionError(f'{type_name}: the stamp is not at byte {_STAMP_AT}')
    offsets = tuple(data.find(mark) for mark in marks)
    if any(mark and (at < 0 or data.find(mark, at + 1) >= 0)
           for at, mark in zip(offsets, marks, strict=True)):
        raise AssertionError(f'{type_name}: a marker is not found once in the template')
    return data, offsets


def _rows(template: Template, count: int, stamps: npt.NDArray[np.int64] | None,
          columns: Sequence[npt.NDArray[Any]]) -> ByteRows:
    # The template repeated, the stamps and each column's bytes (C-ordered rows) in place.
    data, offsets = template
    rows = np.repeat(np.frombuffer(data, dtype=np.uint8).reshape(1, -1), count, axis=0)
    if stamps is not None:
        sec, nanosec = np.divmod(stamps, 1_000_000_000)
        pair = np.empty((count, 2), dtype='<u4')
        pair[:, 0] = sec.astype('<i4').view('<u4')
        pair[:, 1] = nanosec
        rows[:, _STAMP_AT:_STAMP_AT + 8] = pair.view(np.uint8)
    for at, column in zip(offsets, columns, strict=True):
        width = column.dtype.itemsize * math.prod(column.shape[1:])
        raw = np.ascontiguousarray(column).view(np.uint8).reshape(count, width)
        rows[:, at:at + raw.shape[1]] = raw
    return rows


def _samples(values: npt.ArrayLike, count: int) -> FloatArray:
    # (K, m) float64 rows of one sample each (a (K,) array is one value per sample).
    array = np.asarray(values, dtype='<f8')
    if array.ndim == 0 or array.shape[0] != count:
        raise ValueError(f'{count} stamps but values of shape {array.shape}')
    return array.reshape(count, math.prod(array.shape[1:]))


def _stamps(t: npt.ArrayLike, arrays: Sequence[FloatArray],
            single: Callable[[int, float], object]) -> npt.NDArray[np.int64]:
    # The builders' checks on every sample at once: the first sample whose stamp or values are
    # not finite goes to the builder (`single(k, t_k)`), which raises its error. Stamps are
    # int64 ns whose seconds fit builtin_interfaces/Time's int32.
    seconds = np.asarray(t, dtype=np.float64).reshape(-1)
    bad = ~np.isfinite(seconds)
    for array in arrays:
        bad |= ~np.isfinite(array).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        single(k, float(seconds[k]))
        raise AssertionError(f'sample {k} failed the row checks but not the builder')
    ns = conversions.seconds_to_ns_array(seconds)
    if ns.size and not (ns.min() >= -2**31 * 10**9 and ns.max() < 2**31 * 10**9):
        raise MessageError('a stamp is beyond the int32 seconds of builtin_interfaces/Time')
    return ns


def joint_state_rows(t: npt.ArrayLike, joints: Sequence[str], position: npt.ArrayLike,
                     velocity: npt.ArrayLike | None = None, effort: npt.ArrayLike | None = None,
                     frame_id: str = BASE_FRAME) -> ByteRows:
    """Return K JointStates (`conversions.joint_state_msg`) as the rows of a uint8 array.

    Stamps t [s] (K,); θ [rad], θ̇ [rad/s], τ [N m] (K, n) for the n ``joints``; a None
    velocity or effort leaves the field empty in every message.
    """
    count = np.size(t)
    given = [(key, _samples(a, count)) for key, a in (('position', position),
                                                      ('velocity', velocity),
                                                      ('effort', effort)) if a is not None]
    arrays = dict(given)

    def single(k: int, t_k: float) -> object:
        velocity, effort = (arrays[key][k] if key in arrays else None
                            for key in ('velocity', 'effort'))
        return conversions.joint_state_msg(t_k, list(joints), arrays['position'][k], velocity,
                                           effort, frame_id)

    if count and any(a.shape[1] != len(joints) for a in arrays.values()):
        single(0, float(np.reshape(t, -1)[0]))  # its MessageError names the field's length
    return _rows(_joint_state_template(tuple(joints), frame_id, tuple(arrays)), count,
                 _stamps(t, list(arrays.values()), single), list(arrays.values()))


@lru_cache(maxsize=16)
def _joint_state_template(joints: tuple[str, ...], frame_id: str,
                          fields: tuple[str, ...]) -> Template:
    marks = {key: _marks(len(joints), salt) for salt, key in enumerate(fields)}
    msg = conversions.joint_state_msg(_MARK_T, joints, marks['position'], marks.get('velocity'),
                                      marks.get('effort'), frame_id, rosbags_class)
    return _template(msg, 'sensor_msgs/msg/JointState', [m.tobytes() for m in marks.values()])


def effort_command_rows(tau: npt.ArrayLike) -> ByteRows:
    """Return K effort commands (`conversions.effort_command_msg`, τ [N m] (K, n)) as rows."""
    values = np.asarray(tau, dtype='<f8')
    values = _samples(values, values.shape[0] if values.ndim else 1)
    if not np.isfinite(values).all():
        conversions.effort_command_msg(values[int(np.argmax(~np.isfinite(values).all(axis=1)))])
    return _rows(_command_template(values.shape[1]), values.shape[0], None, [values])


@lru_cache(maxsize=4)
def _command_template(n: int) -> Template:
    marks = _marks(n, 0)
    msg = conversions.effort_command_msg(marks, classes=rosbags_class)
    return _template(msg, 'std_msgs/msg/Float64MultiArray', [marks.tobytes()])


def clock_rows(t: npt.ArrayLike) -> ByteRows:
    """Return K clocks (`conversions.clock_msg`, t [s] (K,)) as uint8 rows (K, 12)."""
    ns = _stamps(t, [], lambda _, t_k: conversions.clock_msg(t_k))
    return _rows(_clock_template(), ns.size, ns, [])


@lru_cache(maxsize=1)
def _clock_template() -> Template:
    msg = conversions.clock_msg(_MARK_T, classes=rosbags_class)
    return _template(msg, 'rosgraph_msgs/msg/Clock', [])


def beam_cloud_rows(t: npt.ArrayLike, r: npt.ArrayLike, u: npt.ArrayLike, u_dot: npt.ArrayLike,
                    frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K beam clouds (`conversions.beam_cloud_msg`) as uint8 rows.

    Stamps t [s] (K,), points r_k [m] (P,) shared, u(t, r_k) [m] and ∂u/∂t [m/s] (K, P).
    """
    count = np.size(t)
    u_rows, u_dot_rows = _samples(u, count), _samples(u_dot, count)
    points_r = np.broadcast_to(np.asarray(r, dtype=np.float64).reshape(1, -1),
                               (count, np.size(r)))

    def single(k: int, t_k: float) -> object:
        return conversions.beam_cloud_msg(t_k, r, u_rows[k], u_dot_rows[k], frame_id)

    if count and not u_rows.shape[1] == u_dot_rows.shape[1] == points_r.shape[1]:
        single(0, float(np.reshape(t, -1)[0]))  # its MessageError names the field's length
    ns = _stamps(t, [points_r, u_rows, u_dot_rows], single)
    points = conversions.cloud_points(r, u_rows, u_dot_rows)
    return _rows(_cloud_template(points.shape[1], frame_id), count, ns, [points])


@lru_cache(maxsize=4)
def _cloud_template(p: int, frame_id: str) -> Template:
    r, u, u_dot = (_marks(p, salt) for salt in range(3))
    msg = conversions.beam_cloud_msg(_MARK_T, r, u, u_dot, frame_id, classes=rosbags_class)
    return _template(msg, 'sensor_msgs/msg/PointCloud2',
                     [conversions.cloud_points(r, u, u_dot).tobytes()])


def tip_rows(t: npt.ArrayLike, length: float, deflection: npt.ArrayLike,
             frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K tips (`conversions.tip_msg`: l [m], u(t,l) [m] (K,)) as uint8 rows."""
    count = np.size(t)
    points = np.zeros((count, 3))
    points[:, 0], points[:, 1] = length, _samples(deflection, count)[:, 0]
    ns = _stamps(t, [points], lambda k, t_k: conversions.tip_msg(t_k, *points[k, :2]))
    return _rows(_tip_template(frame_id), count, ns, [points])


@lru_cache(maxsize=4)
def _tip_template(frame_id: str) -> Template:
    marks = _marks(3, 0)
    marks[2] = 0.0  # z
    msg = conversions.tip_msg(_MARK_T, marks[0], marks[1], frame_id, classes=rosbags_class)
    return _template(msg, 'geometry_msgs/msg/PointStamped', [marks.tobytes()])


def root_wrench_rows(t: npt.ArrayLike, moment: npt.ArrayLike, shear: npt.ArrayLike,
                     frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K root wrenches (`conversions.root_wrench_msg`) as uint8 rows.

    ``moment`` EI u''(t,0) [N m] and ``shear`` EI u'''(t,0) [N], shape (K,) each.
    """
    count = np.size(t)
    moments, shears = _samples(moment, count), _samples(shear, count)
    ns = _stamps(t, [moments, shears],
                 lambda k, t_k: conversions.root_wrench_msg(t_k, moments[k, 0], shears[k, 0]))
    return _rows(_wrench_template(frame_id), count, ns, [shears, moments])


@lru_cache(maxsize=4)
def _wrench_template(frame_id: str) -> Template:
    shear, moment = _marks(2, 0)
    msg = conversions.root_wrench_msg(_MARK_T, moment, shear, frame_id, classes=rosbags_class)
    return _template(msg, 'geometry_msgs/msg/WrenchStamped',
                     [np.float64(shear).tobytes(), np.float64(moment).tobytes()])

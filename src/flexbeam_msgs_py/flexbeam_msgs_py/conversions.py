"""Arrays ↔ messages for every topic of the contract (issue 4, :mod:`flexbeam_msgs_py.topics`).

Builders take numpy arrays and a time in seconds and return a message; readers take a message
and return arrays, raising :class:`~flexbeam_msgs_py.errors.MessageError` when the message
breaks the contract (NaN, wrong length, missing or duplicate joint), so a node can log and drop
it. The nodes and the embedded runner both go through these functions, which is why a bag
recorded from either looks the same.

Frames and signs
----------------
``beam_root`` has its origin at the clamp (r = 0), x along the undeformed beam axis e3, y along
its normal n3 (the direction of the deflection u(t,r)) and z out of the vertical plane.

Root wrench (``WrenchStamped``): ``torque.z = EI u''(t,0)`` [N m] and ``force.y = EI u'''(t,0)``
[N]; every other component is 0. For a static load P [N] at the tip along +y,
u = P r²(3l − r)/(6 EI), so ``torque.z = +P l`` (the moment the beam exerts on the clamp about
+z) and ``force.y = −P`` (the force the clamp exerts on the beam). A wrist force/torque sensor
between link 3 and the beam, reporting the load the beam applies to it, reads
``(force.y, torque.z) = (+P, +P l)``: flip the sign of ``force.y`` to compare.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import functools
from functools import lru_cache
import math
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from flexbeam_msgs_py import cdr
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import (
    as_float64,
    deserialize,
    float64_array,
    message_class,
    uint8_array,
)
from flexbeam_msgs_py.topics import BASE_FRAME, BEAM_FRAME

FloatArray = npt.NDArray[np.float64]
T = TypeVar('T')

_NS_PER_S = 1_000_000_000
#: |t| below this [s] is within int64 nanoseconds for sure (2**63 ns ≈ 292 years).
_INT64_SECONDS = 9.2e9

# sensor_msgs/msg/PointField datatype constants.
_FLOAT32, _FLOAT64 = 7, 8
# PointCloud2 layout of the beam field: float32 x, y, z for viewers, then float64 r, u, u_dot
# on 8-byte boundaries (x = r, y = u, z = 0 in beam_root). (name, offset, datatype)
_CLOUD_FIELDS = (
    ('x', 0, _FLOAT32), ('y', 4, _FLOAT32), ('z', 8, _FLOAT32),
    ('r', 16, _FLOAT64), ('u', 24, _FLOAT64), ('u_dot', 32, _FLOAT64),
)
_CLOUD_DTYPE = np.dtype({
    'names': [name for name, _, _ in _CLOUD_FIELDS],
    'formats': ['<f4' if kind == _FLOAT32 else '<f8' for _, _, kind in _CLOUD_FIELDS],
    'offsets': [offset for _, offset, _ in _CLOUD_FIELDS],
    'itemsize': 40,
})


# --- time -------------------------------------------------------------------------------------

def seconds_to_ns(t: float) -> int:
    """Return time ``t`` [s] as integer nanoseconds (rounded to the nearest)."""
    return round(t * _NS_PER_S)


def seconds_to_ns_array(t: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Return times ``t`` [s] (shape (K,)) as int64 nanoseconds, each :func:`seconds_to_ns`.

    Raises
    ------
    ValueError, OverflowError
        As :func:`seconds_to_ns` for the first non-finite time; OverflowError beyond int64.
    """
    seconds = np.asarray(t, dtype=np.float64).reshape(-1)
    if seconds.size and not (seconds.min() > -_INT64_SECONDS
                             and seconds.max() < _INT64_SECONDS):
        with np.errstate(over='ignore', invalid='ignore'):  # huge or not finite
            inside = np.abs(np.rint(seconds * _NS_PER_S)) < 2.0**63
        if not inside.all():
            bad = float(seconds[np.argmin(inside)])
            seconds_to_ns(bad)  # raises for NaN and inf
            raise OverflowError(f'time {bad!r} s does not fit int64 nanoseconds')
    # np.rint rounds half to even, as round() does, on the same float64 product.
    stamps: npt.NDArray[np.int64] = np.rint(seconds * _NS_PER_S).astype(np.int64)
    return stamps


def stamp_from_ns(ns: int) -> Any:
    """Return a ``builtin_interfaces/msg/Time`` for ``ns`` [ns] (nanosec in [0, 1e9))."""
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    return message_class('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def stamp_from_seconds(t: float) -> Any:
    """Return a ``builtin_interfaces/msg/Time`` for ``t`` [s]."""
    return stamp_from_ns(seconds_to_ns(t))


def stamp_to_ns(stamp: Any) -> int:
    """Return a ``builtin_interfaces/msg/Time`` as integer nanoseconds."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def stamp_to_seconds(stamp: Any) -> float:
    """Return a ``builtin_interfaces/msg/Time`` in seconds."""
    return stamp_to_ns(stamp) / _NS_PER_S


def _sec_nanosec(t: float) -> tuple[int, int]:
    # (sec, nanosec) of stamp_from_seconds(t), without the message object.
    sec, nanosec = divmod(seconds_to_ns(t), _NS_PER_S)
    return sec, nanosec


def _header(t: float, frame_id: str) -> Any:
    return message_class('std_msgs/msg/Header')(stamp=stamp_from_seconds(t), frame_id=frame_id)


def _finite(values: FloatArray, what: str) -> FloatArray:
    # The ndarray method: np.all's dispatch costs more than the check on 3 values.
    if not np.isfinite(values).all():
        raise MessageError(f'{what} is not finite: {values.tolist()!r}')
    return values


def _vector(values: npt.ArrayLike, what: str, length: int | None = None) -> FloatArray:
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if length is not None and array.size != length:
        raise MessageError(f'{what} needs {length} values, got {array.size}')
    return _finite(array, what)


# --- /clock -----------------------------------------------------------------------------------

def clock_msg(t: float) -> Any:
    """Return a ``rosgraph_msgs/msg/Clock`` holding simulation time ``t`` [s]."""
    return message_class('rosgraph_msgs/msg/Clock')(clock=stamp_from_seconds(t))


def clock_cdr(t: float) -> bytes:
    """Return the CDR bytes of :func:`clock_msg` (t [s]) without building the message."""
    return cdr.clock_cdr(*_sec_nanosec(t))


def clock_seconds(msg: Any) -> float:
    """Return the time [s] a ``rosgraph_msgs/msg/Clock`` holds."""
    return stamp_to_seconds(msg.clock)


# --- JointState -------------------------------------------------------------------------------

@dataclass(frozen=True)
class JointSample:
    """Joint values read from a JointState, in the order of the requested joints.

    Parameters
    ----------
    t : float
        Header stamp [s].
    position : ndarray
        θ [rad].
    velocity : ndarray or None
        θ̇ [rad/s]; None when the message has no velocities.
    effort : ndarray or None
        τ [N m]; None when the message has no efforts.
    """

    t: float
    position: FloatArray
    velocity: FloatArray | None
    effort: FloatArray | None


def joint_state_msg(
    t: float,
    names: tuple[str, ...] | list[str],
    position: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    effort: npt.ArrayLike | None = None,
    frame_id: str = BASE_FRAME,
) -> Any:
    """Return a ``sensor_msgs/msg/JointState``.

    Parameters
    ----------
    t : float
        Simulation time of the state [s].
    names : sequence of str
        Joint names, in the order of the arrays.
    position : array_like
        θ [rad] (or θ̂ for the estimate topic).
    velocity : array_like or None
        θ̇ [rad/s]; None leaves the field empty.
    effort : array_like or None
        τ applied [N m]; None leaves the field empty.
    frame_id : str
        Header frame (``base_link``, as ros2_control's joint_state_broadcaster).
    """
    n = len(names)
    cls = message_class('sensor_msgs/msg/JointState')
    fields = {'position': _vector(position, 'JointState position', n)}
    for key, values in (('velocity', velocity), ('effort', effort)):
        fields[key] = (np.empty(0) if values is None
                       else _vector(values, f'JointState {key}', n))
    return cls(
        header=_header(t, frame_id),
        name=list(names),
        **{key: float64_array(cls, values) for key, values in fields.items()},
    )


def joint_state_cdr(
    t: float,
    names: tuple[str, ...] | list[str],
    position: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    effort: npt.ArrayLike | None = None,
    frame_id: str = BASE_FRAME,
) -> bytes:
    """Return the CDR bytes of :func:`joint_state_msg` (same arguments, same checks).

    The bytes are packed directly (``flexbeam_msgs_py.cdr``): what the embedded runner writes
    every period, without a message object.
    """
    n = len(names)
    given = [values for values in (position, velocity, effort) if values is not None]
    # The runner's case, n finite values in each given array, checked at once; anything else
    # takes the checks of joint_state_msg (which name the array at fault).
    try:
        block = np.asarray(given, dtype='<f8')
    except ValueError:  # arrays of different lengths
        block = _EMPTY
    if block.shape == (len(given), n) and np.isfinite(block).all():
        sizes = (n, 0 if velocity is None else n, 0 if effort is None else n)
        return cdr.joint_state_values_cdr(*_sec_nanosec(t), frame_id, names, sizes,
                                          block.tobytes())
    arrays = [_vector(position, 'JointState position', n)]
    for key, values in (('velocity', velocity), ('effort', effort)):
        arrays.append(_EMPTY if values is None else _vector(values, f'JointState {key}', n))
    return cdr.joint_state_cdr(*_sec_nanosec(t), frame_id, names, *arrays)


_EMPTY = np.empty(0)


def joint_state_arrays(msg: Any, joints: tuple[str, ...] | list[str]) -> JointSample:
    """Read ``joints`` (by name) from a JointState with any order and extra joints.

    Velocity or effort may be empty (→ None). Where a joint has no such interface,
    ros2_control's joint_state_broadcaster writes NaN: all-NaN velocities or efforts of the
    requested joints also read as None.

    Raises
    ------
    MessageError
        Duplicate or missing joint, a field whose length differs from ``name``, NaN position,
        or velocity/effort NaN for only some of the requested joints.
    """
    return joint_sample(stamp_to_seconds(msg.header.stamp), tuple(msg.name),
                        as_float64(msg.position), as_float64(msg.velocity),
                        as_float64(msg.effort), joints)


def joint_state_cdr_arrays(data: bytes | memoryview,
                           joints: tuple[str, ...] | list[str]) -> JointSample:
    """:func:`joint_state_arrays` of the message serialised in ``data`` (CDR bytes).

    Read without a message object (``flexbeam_msgs_py.cdr.parse_joint_state``); bytes that
    are not a plain little-endian JointState go through the generic deserialiser, which raises
    the MessageError.
    """
    block = cdr.parse_joint_state_block(data)
    if block is not None:
        # All three arrays present: one selection and one finiteness check for the common
        # case; anything else takes joint_sample's rules (which name what is wrong).
        sec, nanosec, names, values = block
        picked = values[:, _joint_index(names, tuple(joints))]
        if np.isfinite(picked).all():
            return JointSample(t=(sec * _NS_PER_S + nanosec) / _NS_PER_S, position=picked[0],
                               velocity=picked[1], effort=picked[2])
    fields = cdr.parse_joint_state(data)
    if fields is None:
        return joint_state_arrays(deserialize(data, 'sensor_msgs/msg/JointState'), joints)
    t = (fields.sec * _NS_PER_S + fields.nanosec) / _NS_PER_S
    return joint_sample(t, fields.names, fields.position, fields.velocity, fields.effort,
                        joints)


@lru_cache(maxsize=64)
def _joint_index(names: tuple[str, ...], joints: tuple[str, ...]) -> npt.NDArray[np.intp]:
    # Where each requested joint is in the message (a recorded topic repeats one name list).
    if len(set(names)) != len(names):
        raise MessageError(f'JointState names are not distinct: {list(names)!r}')
    missing = [joint for joint in joints if joint not in names]
    if missing:
        raise MessageError(f'JointState lacks joints {missing!r}: expected {list(joints)!r}, '
                           f'got {list(names)!r}')
    index = np.array([names.index(joint) for joint in joints], dtype=np.intp)
    index.setflags(write=False)
    return index


def joint_sample(
    t: float,
    names: tuple[str, ...],
    position: FloatArray,
    velocity: FloatArray,
    effort: FloatArray,
    joints: tuple[str, ...] | list[str],
) -> JointSample:
    """Apply the rules of :func:`joint_state_arrays` to the decoded fields of a JointState.

    Parameters
    ----------
    t : float
        header.stamp [s].
    names : tuple of str
        JointState.name.
    position, velocity, effort : ndarray
        The message's arrays (θ [rad], θ̇ [rad/s], τ [N m]; velocity and effort may be empty).
    joints : sequence of str
        The joints wanted, in model order.

    Raises
    ------
    MessageError
        As :func:`joint_state_arrays`.
    """
    index = _joint_index(names, tuple(joints))
    if position.size != len(names):
        raise MessageError(f'JointState has {len(names)} names but {position.size} positions')
    selected: dict[str, FloatArray | None] = {}
    for key, values in (('velocity', velocity), ('effort', effort)):
        if values.size == 0:
            selected[key] = None
            continue
        if values.size != len(names):
            raise MessageError(f'JointState has {len(names)} names but {values.size} {key} '
                               'values')
        picked = values[index]
        if np.isnan(picked).all():
            selected[key] = None
            continue
        selected[key] = _finite(picked, f'JointState {key} of {list(joints)!r}')
    return JointSample(
        t=t,
        position=_finite(position[index], f'JointState position of {list(joints)!r}'),
        velocity=selected['velocity'],
        effort=selected['effort'],
    )


# --- effort command ---------------------------------------------------------------------------

def effort_command_msg(tau: npt.ArrayLike) -> Any:
    """Return a ``std_msgs/msg/Float64MultiArray`` τ command [N m], in joint order.

    The layout is empty: ros2_control's JointGroupEffortController ignores it.
    """
    cls = message_class('std_msgs/msg/Float64MultiArray')
    layout = message_class('std_msgs/msg/MultiArrayLayout')(dim=[], data_offset=0)
    return cls(layout=layout, data=float64_array(cls, _vector(tau, 'effort command')))


def effort_command_cdr(tau: npt.ArrayLike) -> bytes:
    """Return the CDR bytes of :func:`effort_command_msg` (τ [N m]) without the message."""
    return cdr.float64_multi_array_cdr(_vector(tau, 'effort command'))


def effort_command_array(msg: Any, n_joints: int) -> FloatArray | None:
    """Read τ [N m] from an effort command; None for an all-NaN message ("no command yet").

    Raises
    ------
    MessageError
        Wrong length (the controller's "command size does not match") or partly NaN.
    """
    data = as_float64(msg.data)
    if data.size != n_joints:
        raise MessageError(f'effort command needs {n_joints} values, got {data.size}')
    if np.isnan(data).all():
        return None
    return _finite(data.copy(), 'effort command')


# --- beam field (PointCloud2) -----------------------------------------------------------------

@dataclass(frozen=True)
class BeamField:
    """Beam deflection sampled along the beam.

    Parameters
    ----------
    t : float
        Header stamp [s].
    r : ndarray
        Sample points r_k ∈ [0, l] [m].
    u : ndarray
        Deflection u(t, r_k) [m].
    u_dot : ndarray
        Deflection rate ∂u/∂t(t, r_k) [m/s].
    """

    t: float
    r: FloatArray
    u: FloatArray
    u_dot: FloatArray


def beam_cloud_msg(
    t: float, r: npt.ArrayLike, u: npt.ArrayLike, u_dot: npt.ArrayLike,
    frame_id: str = BEAM_FRAME,
) -> Any:
    """Return a ``sensor_msgs/msg/PointCloud2`` of the beam at the points r_k.

    Each point has float32 ``x, y, z`` = (r_k, u(t,r_k), 0) for viewers and float64 ``r``,
    ``u``, ``u_dot`` (exact values) in frame ``beam_root``.
    """
    points = _cloud_points(r, u, u_dot)
    n = points.size
    cls = message_class('sensor_msgs/msg/PointCloud2')
    field_cls = message_class('sensor_msgs/msg/PointField')
    fields = [field_cls(name=name, offset=offset, datatype=kind, count=1)
              for name, offset, kind in _CLOUD_FIELDS]
    return cls(
        header=_header(t, frame_id), height=1, width=n, fields=fields, is_bigendian=False,
        point_step=_CLOUD_DTYPE.itemsize, row_step=_CLOUD_DTYPE.itemsize * n,
        data=uint8_array(cls, points.tobytes()), is_dense=True,
    )


def _cloud_points(r: npt.ArrayLike, u: npt.ArrayLike,
                  u_dot: npt.ArrayLike) -> npt.NDArray[np.void]:
    r_k = _vector(r, 'beam r')
    n = r_k.size
    points = np.zeros(n, dtype=_CLOUD_DTYPE)
    points['r'] = r_k
    points['u'] = _vector(u, 'beam u', n)
    points['u_dot'] = _vector(u_dot, 'beam u_dot', n)
    points['x'] = points['r']
    points['y'] = points['u']
    return points


_CLOUD_FIELD_SPECS = tuple((name, offset, kind, 1) for name, offset, kind in _CLOUD_FIELDS)


def beam_cloud_cdr(t: float, r: npt.ArrayLike, u: npt.ArrayLike, u_dot: npt.ArrayLike,
                   frame_id: str = BEAM_FRAME) -> bytes:
    """Return the CDR bytes of :func:`beam_cloud_msg` (same checks) without the message."""
    points = _cloud_points(r, u, u_dot)
    n = points.size
    return cdr.point_cloud2_cdr(*_sec_nanosec(t), frame_id, 1, n, _CLOUD_FIELD_SPECS, False,
                                _CLOUD_DTYPE.itemsize, _CLOUD_DTYPE.itemsize * n,
                                points.tobytes(), True)


def beam_cloud_arrays(msg: Any) -> BeamField:
    """Read r, u, ∂u/∂t from a beam PointCloud2 (any layout with float64 r, u, u_dot fields).

    Raises
    ------
    MessageError
        Missing or non-float64 field, big-endian data, size mismatch, NaN.
    """
    fields = tuple((f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields)
    values = _beam_values(bool(msg.is_bigendian), fields, int(msg.width) * int(msg.height),
                          int(msg.point_step), np.asarray(msg.data, dtype=np.uint8))
    return BeamField(t=stamp_to_seconds(msg.header.stamp), **values)


def _beam_values(is_bigendian: bool, fields: tuple[cdr.PointFieldSpec, ...], n: int, step: int,
                 data: npt.NDArray[np.uint8]) -> dict[str, FloatArray]:
    # The rules of `beam_cloud_arrays` on a cloud's fields: r, u, u_dot by name.
    if is_bigendian:
        raise MessageError('beam PointCloud2 is big-endian; expected little-endian')
    offsets = {name: (offset, datatype) for name, offset, datatype, _ in fields}
    if data.size != n * step:
        raise MessageError(f'beam PointCloud2 has {data.size} bytes, expected '
                           f'{n} points x {step} bytes')
    values: dict[str, FloatArray] = {}
    for name in ('r', 'u', 'u_dot'):
        if name not in offsets or offsets[name][1] != _FLOAT64:
            raise MessageError(f'beam PointCloud2 needs a float64 field {name!r}; has '
                               f'{sorted(offsets)!r}')
        view = np.ndarray(n, dtype='<f8', buffer=data, offset=offsets[name][0], strides=(step,))
        values[name] = _finite(view.astype(np.float64), f'beam {name}')
    return values


# --- tip (PointStamped) -----------------------------------------------------------------------

@dataclass(frozen=True)
class TipSample:
    """Beam tip position in ``beam_root``: (l, u(t,l)).

    Parameters
    ----------
    t : float
        Header stamp [s].
    length : float
        l [m], the x coordinate.
    deflection : float
        u(t, l) [m], the y coordinate.
    """

    t: float
    length: float
    deflection: float


def tip_msg(t: float, length: float, deflection: float, frame_id: str = BEAM_FRAME) -> Any:
    """Return a ``geometry_msgs/msg/PointStamped`` (l, u(t,l), 0) in ``beam_root``."""
    length_, deflection_ = _vector([length, deflection], 'beam tip', 2)
    point = message_class('geometry_msgs/msg/Point')(x=float(length_), y=float(deflection_),
                                                    z=0.0)
    return message_class('geometry_msgs/msg/PointStamped')(header=_header(t, frame_id),
                                                           point=point)


def tip_cdr(t: float, length: float, deflection: float, frame_id: str = BEAM_FRAME) -> bytes:
    """Return the CDR bytes of :func:`tip_msg` (l, u(t,l) [m]) without the message."""
    length_, deflection_ = _vector([length, deflection], 'beam tip', 2)
    return cdr.point_stamped_cdr(*_sec_nanosec(t), frame_id, float(length_), float(deflection_),
                                 0.0)


def tip_values(msg: Any) -> TipSample:
    """Read the tip (l, u(t,l)) from a PointStamped; MessageError on NaN."""
    length, deflection = _vector([msg.point.x, msg.point.y], 'beam tip', 2)
    return TipSample(t=stamp_to_seconds(msg.header.stamp), length=float(length),
                     deflection=float(deflection))


# --- root wrench (WrenchStamped) --------------------------------------------------------------

@dataclass(frozen=True)
class RootWrench:
    """Beam root loads (signs: module docstring).

    Parameters
    ----------
    t : float
        Header stamp [s].
    moment : float
        Bending moment EI u''(t,0) [N m] (``torque.z``).
    shear : float
        Shear force EI u'''(t,0) [N] (``force.y``).
    """

    t: float
    moment: float
    shear: float


def root_wrench_msg(t: float, moment: float, shear: float, frame_id: str = BEAM_FRAME) -> Any:
    """Return a ``geometry_msgs/msg/WrenchStamped``: torque.z = EI u''(0), force.y = EI u'''(0).

    Parameters
    ----------
    t : float
        Simulation time [s].
    moment : float
        EI u''(t,0) [N m].
    shear : float
        EI u'''(t,0) [N].
    frame_id : str
        ``beam_root``.
    """
    moment_, shear_ = _vector([moment, shear], 'root wrench', 2)
    vector = message_class('geometry_msgs/msg/Vector3')
    wrench = message_class('geometry_msgs/msg/Wrench')(
        force=vector(x=0.0, y=float(shear_), z=0.0),
        torque=vector(x=0.0, y=0.0, z=float(moment_)),
    )
    return message_class('geometry_msgs/msg/WrenchStamped')(header=_header(t, frame_id),
                                                            wrench=wrench)


def root_wrench_cdr(t: float, moment: float, shear: float, frame_id: str = BEAM_FRAME) -> bytes:
    """Return the CDR bytes of :func:`root_wrench_msg` (root moment [N m], shear [N])."""
    moment_, shear_ = _vector([moment, shear], 'root wrench', 2)
    return cdr.wrench_stamped_cdr(*_sec_nanosec(t), frame_id, (0.0, float(shear_), 0.0),
                                  (0.0, 0.0, float(moment_)))


def root_wrench_values(msg: Any) -> RootWrench:
    """Read (EI u''(0), EI u'''(0)) from a WrenchStamped; MessageError on NaN."""
    moment, shear = _vector([msg.wrench.torque.z, msg.wrench.force.y], 'root wrench', 2)
    return RootWrench(t=stamp_to_seconds(msg.header.stamp), moment=float(moment),
                      shear=float(shear))


# --- many messages of one topic at once (flexbeam eval) ---------------------------------------

Decode = Callable[[], T]
"""A deferred conversion of one message: returns its value or raises MessageError."""


def _returns(value: T) -> Decode[T]:
    return lambda: value


def _each(messages: cdr.Messages, type_name: str,
          reader: Callable[[Any], T]) -> list[Decode[T]]:
    # One message at a time through the generic deserialiser (any layout, named errors).
    return [functools.partial(lambda data: reader(deserialize(data, type_name)), data)
            for data in cdr.message_list(messages)]


def _seconds(stamp_ns: npt.NDArray[np.int64]) -> list[float]:
    # ns / 1e9 as stamp_to_seconds: both are exact in float64 below 2**53 ns (104 days).
    seconds: list[float] = (stamp_ns / _NS_PER_S).tolist()
    return seconds


def joint_state_decoders(
    messages: cdr.Messages,
    joints: tuple[str, ...] | list[str],
    type_name: str = 'sensor_msgs/msg/JointState',
) -> list[Decode[JointSample]]:
    """:func:`joint_state_arrays` of each CDR message, read in bulk where the layout allows.

    Messages of one layout are read as columns (``flexbeam_msgs_py.cdr.joint_state_columns``);
    a message whose requested values are not all finite, or a topic without one layout, goes
    through the message-by-message rules, so every result and error is that of
    :func:`joint_state_arrays` on the deserialised message.

    Returns
    -------
    list of callable
        One per message: returns its JointSample or raises MessageError.
    """
    columns = cdr.joint_state_columns(messages) if len(messages) else None
    if columns is None:
        return _each(messages, type_name, lambda msg: joint_state_arrays(msg, joints))
    names, n = columns.names, len(columns.names)
    arrays = (columns.position, columns.velocity, columns.effort)
    t = _seconds(columns.stamp_ns)

    def rule(k: int) -> Decode[JointSample]:
        return lambda: joint_sample(t[k], names, arrays[0][k], arrays[1][k], arrays[2][k],
                                    joints)

    try:
        index = _joint_index(names, tuple(joints))
    except MessageError:
        return [rule(k) for k in range(len(messages))]
    # Position always, velocity and effort either full (n values) or empty (read as None).
    present = [a.shape[1] == n for a in arrays]
    if not present[0] or not all(p or a.shape[1] == 0 for p, a in zip(present, arrays,
                                                                        strict=True)):
        return [rule(k) for k in range(len(messages))]
    picked = np.stack([a[:, index] for a, p in zip(arrays, present, strict=True) if p], axis=1)
    finite = np.all(np.isfinite(picked), axis=(1, 2)).tolist()

    def fast(k: int) -> JointSample:
        row = picked[k]  # the present fields in order: position, [velocity], [effort]
        velocity = row[1] if present[1] else None
        effort = row[1 + present[1]] if present[2] else None
        return JointSample(t[k], row[0], velocity, effort)

    return [_returns(fast(k)) if finite[k] else rule(k) for k in range(len(messages))]


def effort_command_decoders(messages: cdr.Messages,
                            n_joints: int) -> list[Decode[FloatArray | None]]:
    """:func:`effort_command_array` of each CDR message, read in bulk where the layout allows."""
    generic = _each(messages, 'std_msgs/msg/Float64MultiArray',
                    lambda msg: effort_command_array(msg, n_joints))
    data = cdr.float64_multi_array_columns(messages) if len(messages) else None
    if data is None or data.shape[1] != n_joints:
        return generic
    # Finite rows are commands; NaN rows (no command, or a broken one) take the rules.
    finite = np.all(np.isfinite(data), axis=1).tolist()
    return [_returns(data[k]) if finite[k] else generic[k] for k in range(len(messages))]


def tip_decoders(messages: cdr.Messages) -> list[Decode[TipSample]]:
    """:func:`tip_values` of each CDR PointStamped, read in bulk where the layout allows."""
    columns = cdr.point_stamped_columns(messages) if len(messages) else None
    if columns is None:
        return _each(messages, 'geometry_msgs/msg/PointStamped', tip_values)
    t = _seconds(columns.stamp_ns)
    x, y = columns.values[:, 0].tolist(), columns.values[:, 1].tolist()
    return [functools.partial(_tip_sample, t[k], x[k], y[k]) for k in range(len(messages))]


def _tip_sample(t: float, x: float, y: float) -> TipSample:
    length, deflection = _vector([x, y], 'beam tip', 2)
    return TipSample(t=t, length=float(length), deflection=float(deflection))


def root_wrench_decoders(messages: cdr.Messages) -> list[Decode[RootWrench]]:
    """:func:`root_wrench_values` of each CDR WrenchStamped, in bulk where the layout allows."""
    columns = cdr.wrench_stamped_columns(messages) if len(messages) else None
    if columns is None:
        return _each(messages, 'geometry_msgs/msg/WrenchStamped', root_wrench_values)
    t = _seconds(columns.stamp_ns)
    # Row layout: force x, y, z, torque x, y, z.
    moment, shear = columns.values[:, 5].tolist(), columns.values[:, 1].tolist()
    return [functools.partial(_root_wrench, t[k], moment[k], shear[k])
            for k in range(len(messages))]


def _root_wrench(t: float, moment: float, shear: float) -> RootWrench:
    moment_, shear_ = _vector([moment, shear], 'root wrench', 2)
    return RootWrench(t=t, moment=float(moment_), shear=float(shear_))


@dataclass(frozen=True)
class BeamColumns:
    """Beam PointCloud2 messages of one layout as columns (:func:`beam_cloud_columns`).

    Parameters
    ----------
    t : ndarray, shape (K,)
        Header stamps [s].
    r, u, u_dot : ndarray, shape (K, n)
        Sample points r_k [m], deflection u(t, r_k) [m], rate ∂u/∂t(t, r_k) [m/s] per message.
    finite : ndarray of bool, shape (K,)
        Rows whose r, u and ∂u/∂t are all finite: exactly what :func:`beam_cloud_arrays`
        returns for that message; the other rows break its rules (NaN).
    """

    t: FloatArray
    r: FloatArray
    u: FloatArray
    u_dot: FloatArray
    finite: npt.NDArray[np.bool_]


def beam_cloud_columns(messages: cdr.Messages) -> BeamColumns | None:
    """Read many beam PointCloud2 CDR messages of one layout at once.

    The first message is read (`cdr.parse_point_cloud2`, else deserialised) by the rules of
    :func:`beam_cloud_arrays`; the others must share its layout (same fields, width and frame:
    only the stamp and the point data differ), and then r, u, ∂u/∂t are strided views of one
    array.

    Returns
    -------
    BeamColumns or None
        None when there is no message, the first one breaks the rules or the others do not
        share its layout (decode them one by one: :func:`beam_cloud_decoders`).
    """
    if not len(messages):
        return None
    head = cdr.first_message(messages)
    first = _cloud_fields(head)
    if first is None:
        return None
    n, step = first.width * first.height, first.point_step
    try:
        _beam_values(first.is_bigendian, first.fields, n, step, first.data)
    except MessageError:
        return None
    size = first.data.size
    start = len(head) - 1 - size  # the point data, then the bool is_dense
    rows = cdr.uniform_rows(messages, [(4, 8), (start, size)])
    if rows is None or bytes(head[start:start + size]) != first.data.tobytes():
        return None
    offsets = {name: offset for name, offset, _, _ in first.fields}
    # Strided views of the (C-contiguous) rows themselves, copied once each: every field lies
    # inside the point data (`beam_cloud_arrays` read the first message with these offsets).
    r, u, u_dot = (np.ndarray((rows.shape[0], n), dtype='<f8', buffer=rows,
                              offset=start + offsets[name], strides=(rows.shape[1], step)
                              ).astype(np.float64)
                   for name in ('r', 'u', 'u_dot'))
    finite = cdr.finite_rows(r, u, u_dot)
    return BeamColumns(cdr.stamps_ns(rows) / _NS_PER_S, r, u, u_dot, finite)


def _cloud_fields(data: bytes | memoryview) -> cdr.PointCloud2Fields | None:
    # The first cloud's fields: read directly where the bytes allow (`cdr.parse_point_cloud2`),
    # else by the generic deserialiser (None when it cannot read them either).
    parsed = cdr.parse_point_cloud2(data)
    if parsed is not None:
        return parsed
    try:
        msg = deserialize(data, 'sensor_msgs/msg/PointCloud2')
    except MessageError:
        return None
    return cdr.PointCloud2Fields(
        int(msg.header.stamp.sec), int(msg.header.stamp.nanosec), str(msg.header.frame_id),
        int(msg.height), int(msg.width),
        tuple((f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields),
        bool(msg.is_bigendian), int(msg.point_step), int(msg.row_step),
        np.asarray(msg.data, dtype=np.uint8), bool(msg.is_dense))


def beam_cloud_decoders(messages: cdr.Messages) -> list[Decode[BeamField]]:
    """:func:`beam_cloud_arrays` of each CDR PointCloud2, read in bulk where the layout allows.

    The messages are read as :func:`beam_cloud_columns`; a row that is not finite, or every
    message when they do not share one layout, goes through the message-by-message rules.
    """
    generic = _each(messages, 'sensor_msgs/msg/PointCloud2', beam_cloud_arrays)
    columns = beam_cloud_columns(messages)
    if columns is None:
        return generic
    t, finite = columns.t.tolist(), columns.finite.tolist()
    return [_returns(BeamField(t[k], columns.r[k], columns.u[k], columns.u_dot[k]))
            if finite[k] else generic[k] for k in range(len(messages))]


# --- many messages of one topic at once (the compiled runner) ---------------------------------
#
# The ``*_cdr_rows`` builders pack K messages of one topic: row k of the returned (K, L) uint8
# array is byte for byte the ``*_cdr`` of sample k, packed with numpy from one template
# message (``flexbeam_msgs_py.cdr``'s ``*_rows``). The checks are those of the single
# builders, made on all rows at once; the first sample that fails is handed to the single
# builder, which raises its own error. The runner passes the rows to
# ``flexbeam_bringup.recording.Recorder.write_block``.

ByteRows = npt.NDArray[np.uint8]
#: |t| below this [s] is a valid stamp for sure (sec fits the int32 of builtin_interfaces/Time).
_SAFE_SECONDS = 2.0**31 - 1.0
#: Nanoseconds of the int32 sec range's end, 2**31 s (exact in float64).
_STAMP_END_NS = 2.0**31 * _NS_PER_S


def _times(t: npt.ArrayLike) -> FloatArray:
    return np.asarray(t, dtype=np.float64).reshape(-1)


def _samples(values: npt.ArrayLike, count: int) -> FloatArray:
    # (K, m) float64 rows of one sample each (a (K,) array is one value per sample).
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 0 or array.shape[0] != count:
        raise ValueError(f'{count} stamps but values of shape {array.shape}')
    return array.reshape(count, math.prod(array.shape[1:]))


def _check_rows(count: int, unchecked: FloatArray | None, arrays: Sequence[FloatArray],
                single: Callable[[int], object]) -> None:
    # Values finite and the ``unchecked`` stamps valid (None: none to check), all rows at
    # once; otherwise the first failing sample goes to the single builder, which raises its
    # error (value checks, then the stamp).
    if unchecked is None and all(np.isfinite(a).all() for a in arrays):
        return
    bad = np.zeros(count, dtype=bool)
    if unchecked is not None:
        with np.errstate(over='ignore', invalid='ignore'):
            ns = np.rint(unchecked * _NS_PER_S)
            bad |= ~((ns >= -_STAMP_END_NS) & (ns < _STAMP_END_NS))
    for array in arrays:
        bad |= ~np.isfinite(array).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        single(k)
        raise AssertionError(f'sample {k} failed the bulk checks but not the single builder')


StampColumns = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]
#: Stamp columns of recently packed stamp arrays, by their bytes: the runner packs several
#: topics with the same stamps per block (read-only arrays; bounded).
_STAMPS: dict[bytes, StampColumns] = {}
_MAX_STAMPS = 8


def _stamp_columns(seconds: FloatArray) -> StampColumns:
    # (sec, nanosec) of _sec_nanosec(t) for each (checked) stamp: rint rounds half to even,
    # as round() does, on the same float64 product; divmod floors as Python's does.
    sec, nanosec = np.divmod(np.rint(seconds * _NS_PER_S).astype(np.int64), _NS_PER_S)
    return sec, nanosec


def _safe_stamps(seconds: FloatArray) -> StampColumns | None:
    # The stamp columns when every stamp is safely inside builtin_interfaces/Time's range,
    # else None (the rows are then checked one by one).
    key = seconds.tobytes()
    cached = _STAMPS.get(key)
    if cached is not None:
        return cached
    if seconds.size and not (seconds.min() > -_SAFE_SECONDS and seconds.max() < _SAFE_SECONDS):
        return None
    columns = _stamp_columns(seconds)
    for column in columns:
        column.setflags(write=False)
    if len(_STAMPS) >= _MAX_STAMPS:
        _STAMPS.clear()
    _STAMPS[key] = columns
    return columns


def _checked_stamps(seconds: FloatArray, arrays: Sequence[FloatArray],
                    single: Callable[[int], object]) -> StampColumns:
    # The stamp columns of rows whose stamps and values pass the single builder's checks.
    stamps = _safe_stamps(seconds)
    _check_rows(seconds.size, seconds if stamps is None else None, arrays, single)
    return _stamp_columns(seconds) if stamps is None else stamps


def joint_state_cdr_rows(
    t: npt.ArrayLike,
    joints: tuple[str, ...] | list[str],
    position: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    effort: npt.ArrayLike | None = None,
    frame_id: str = BASE_FRAME,
) -> ByteRows:
    """Return K :func:`joint_state_cdr` messages as the rows of one uint8 array.

    Parameters
    ----------
    t : array_like, shape (K,)
        Stamps [s].
    joints : sequence of str
        Joint names (n of them).
    position : array_like, shape (K, n)
        θ [rad] (or θ̂).
    velocity, effort : array_like, shape (K, n), or None
        θ̇ [rad/s], τ [N m]; None leaves the field empty in every message.
    frame_id : str
        Header frame.

    Returns
    -------
    ndarray, shape (K, L), uint8
        Row k is ``joint_state_cdr(t[k], joints, position[k], velocity[k], effort[k])``.

    Raises
    ------
    MessageError
        The error of the first sample the single builder rejects (ValueError when the
        arrays do not hold K samples).
    """
    seconds = _times(t)
    count, n = seconds.size, len(joints)
    pos = _samples(position, count)
    vel, eff = (None if a is None else _samples(a, count) for a in (velocity, effort))

    def single(k: int) -> bytes:
        return joint_state_cdr(float(seconds[k]), joints, pos[k],
                               None if vel is None else vel[k], None if eff is None else eff[k],
                               frame_id)

    given = [a for a in (pos, vel, eff) if a is not None]
    if count and any(a.shape[1] != n for a in given):
        single(0)  # a field of the wrong length: its MessageError
    stamps = _checked_stamps(seconds, given, single)
    return cdr.joint_state_rows(*stamps, frame_id, joints, (pos, vel, eff))


def effort_command_cdr_rows(tau: npt.ArrayLike) -> ByteRows:
    """Return K :func:`effort_command_cdr` messages (τ [N m], shape (K, n)) as uint8 rows."""
    values = np.asarray(tau, dtype=np.float64)
    values = _samples(values, values.shape[0] if values.ndim else 1)
    _check_rows(values.shape[0], None, [values], lambda k: effort_command_cdr(values[k]))
    return cdr.float64_multi_array_rows(values)


def clock_cdr_rows(t: npt.ArrayLike) -> ByteRows:
    """Return K :func:`clock_cdr` messages (t [s], shape (K,)) as uint8 rows (K, 12)."""
    seconds = _times(t)
    stamps = _checked_stamps(seconds, [], lambda k: clock_cdr(float(seconds[k])))
    return cdr.clock_rows(*stamps)


def beam_cloud_cdr_rows(t: npt.ArrayLike, r: npt.ArrayLike, u: npt.ArrayLike,
                        u_dot: npt.ArrayLike, frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K :func:`beam_cloud_cdr` messages as uint8 rows.

    Parameters
    ----------
    t : array_like, shape (K,)
        Stamps [s].
    r : array_like, shape (P,) or (K, P)
        Sample points r_k [m] (the same for every message, or one row each).
    u, u_dot : array_like, shape (K, P)
        u(t, r_k) [m], ∂u/∂t(t, r_k) [m/s].
    frame_id : str
        Header frame (``beam_root``).
    """
    seconds = _times(t)
    count = seconds.size
    points_r = np.asarray(r, dtype=np.float64)
    r_rows = (_samples(points_r, count) if points_r.ndim == 2
              else np.broadcast_to(points_r.reshape(-1), (count, points_r.size)))
    u_rows, u_dot_rows = _samples(u, count), _samples(u_dot, count)

    def single(k: int) -> bytes:
        return beam_cloud_cdr(float(seconds[k]), r_rows[k], u_rows[k], u_dot_rows[k],
                              frame_id)

    p = r_rows.shape[1]
    if count and (u_rows.shape[1] != p or u_dot_rows.shape[1] != p):
        single(0)  # its MessageError names the field of the wrong length
    stamps = _checked_stamps(seconds, [r_rows, u_rows, u_dot_rows], single)
    points = np.zeros((count, p), dtype=_CLOUD_DTYPE)
    points['r'], points['u'], points['u_dot'] = r_rows, u_rows, u_dot_rows
    points['x'] = points['r']
    points['y'] = points['u']
    size = _CLOUD_DTYPE.itemsize * p
    return cdr.point_cloud2_rows(*stamps, frame_id, 1, p, _CLOUD_FIELD_SPECS, False,
                                 _CLOUD_DTYPE.itemsize, size,
                                 points.view(np.uint8).reshape(count, size), True)


def _stamped_pairs(seconds: FloatArray, first: npt.ArrayLike, second: npt.ArrayLike,
                   single: Callable[[float, float, float], bytes], width: int,
                   columns: tuple[int, int]) -> tuple[
                       npt.NDArray[np.int64], npt.NDArray[np.int64], FloatArray]:
    # Stamps and the (K, width) doubles of tip / root-wrench rows, ``first`` and ``second``
    # (checked as the singles check them) in the given columns, zeros elsewhere.
    count = seconds.size
    values = np.zeros((count, width))
    values[:, columns[0]] = first
    values[:, columns[1]] = np.asarray(second, dtype=np.float64).reshape(count)
    pairs = values[:, columns]
    sec, nanosec = _checked_stamps(seconds, [pairs], lambda k: single(float(seconds[k]),
                                                                      pairs[k, 0], pairs[k, 1]))
    return sec, nanosec, values


def tip_cdr_rows(t: npt.ArrayLike, length: npt.ArrayLike, deflection: npt.ArrayLike,
                 frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K :func:`tip_cdr` messages (l [m] scalar or (K,), u(t,l) [m] (K,)) as rows."""
    sec, nanosec, points = _stamped_pairs(
        _times(t), length, deflection,
        lambda t_k, length_k, tip_k: tip_cdr(t_k, length_k, tip_k, frame_id), 3, (0, 1))
    return cdr.point_stamped_rows(sec, nanosec, frame_id, points)


def root_wrench_cdr_rows(t: npt.ArrayLike, moment: npt.ArrayLike, shear: npt.ArrayLike,
                         frame_id: str = BEAM_FRAME) -> ByteRows:
    """Return K :func:`root_wrench_cdr` messages (EI u''(t,0) [N m], EI u'''(t,0) [N]) as rows.

    The doubles of each row: force (0, EI u'''(t,0), 0), torque (0, 0, EI u''(t,0)).
    """
    sec, nanosec, wrenches = _stamped_pairs(
        _times(t), moment, shear,
        lambda t_k, moment_k, shear_k: root_wrench_cdr(t_k, moment_k, shear_k, frame_id),
        6, (5, 1))
    return cdr.wrench_stamped_rows(sec, nanosec, frame_id, wrenches)

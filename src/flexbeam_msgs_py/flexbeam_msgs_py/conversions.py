"""Arrays ↔ messages for every topic of the contract (issue 4, :mod:`flexbeam_msgs_py.topics`).

One builder (arrays and t [s] → a message of the ``classes`` given, default
:func:`~flexbeam_msgs_py.messages.message_class`) and one reader (rclpy's or rosbags' message →
arrays, :class:`~flexbeam_msgs_py.errors.MessageError` when it breaks the contract, so a node
can log and drop it) per topic. The nodes, the embedded runner and ``flexbeam eval`` all go
through them: a bag from either looks the same and reads back by the nodes' rules.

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
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import as_float64, float64_array, message_class, uint8_array
from flexbeam_msgs_py.topics import BASE_FRAME, BEAM_FRAME

FloatArray = npt.NDArray[np.float64]
#: Message type name → class (`message_class`, or `messages.rosbags_class` for a bag).
Classes = Callable[[str], Any]

_NS_PER_S = 1_000_000_000
#: |t| below this [s] is within int64 nanoseconds for sure (2**63 ns ≈ 292 years).
_INT64_SECONDS = 9.2e9

# PointCloud2 layout of the beam field (name, offset, PointField datatype): float32 x, y, z
# for viewers, then float64 r, u, u_dot on 8-byte boundaries (x = r, y = u, z = 0).
_FLOAT32, _FLOAT64 = 7, 8
_CLOUD_FIELDS = (('x', 0, _FLOAT32), ('y', 4, _FLOAT32), ('z', 8, _FLOAT32),
                 ('r', 16, _FLOAT64), ('u', 24, _FLOAT64), ('u_dot', 32, _FLOAT64))
CLOUD_DTYPE = np.dtype({'names': [name for name, _, _ in _CLOUD_FIELDS],
                        'formats': ['<f4' if kind == _FLOAT32 else '<f8'
                                    for _, _, kind in _CLOUD_FIELDS],
                        'offsets': [offset for _, offset, _ in _CLOUD_FIELDS], 'itemsize': 40})
"""One point of the beam PointCloud2 (x, y, z float32; r, u, u_dot float64; 40 bytes)."""


def seconds_to_ns(t: float) -> int:
    """Return time ``t`` [s] as integer nanoseconds (rounded to the nearest)."""
    return round(t * _NS_PER_S)


def seconds_to_ns_array(t: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Return times ``t`` [s] (K,) as int64 ns, each :func:`seconds_to_ns` (and its errors)."""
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


def stamp_from_ns(ns: int, classes: Classes = message_class) -> Any:
    """Return a ``builtin_interfaces/msg/Time`` for ``ns`` [ns] (nanosec in [0, 1e9))."""
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    return classes('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def stamp_from_seconds(t: float, classes: Classes = message_class) -> Any:
    """Return a ``builtin_interfaces/msg/Time`` for ``t`` [s]."""
    return stamp_from_ns(seconds_to_ns(t), classes)


def stamp_to_ns(stamp: Any) -> int:
    """Return a ``builtin_interfaces/msg/Time`` as integer nanoseconds."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def stamp_to_seconds(stamp: Any) -> float:
    """Return a ``builtin_interfaces/msg/Time`` in seconds."""
    return stamp_to_ns(stamp) / _NS_PER_S


def _header(t: float, frame_id: str, classes: Classes) -> Any:
    return classes('std_msgs/msg/Header')(stamp=stamp_from_seconds(t, classes),
                                          frame_id=frame_id)


def _finite(values: FloatArray, what: str, joints: Sequence[str] | None = None) -> FloatArray:
    # count_nonzero: half the time of .all() on the few values of a message; the text (of
    # ``joints``, if given) is built only for the error.
    if np.count_nonzero(np.isfinite(values)) != values.size:
        of = '' if joints is None else f' of {list(joints)!r}'
        raise MessageError(f'{what}{of} is not finite: {values.tolist()!r}')
    return values


def _vector(values: npt.ArrayLike, what: str, length: int | None = None) -> FloatArray:
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if length is not None and array.size != length:
        raise MessageError(f'{what} needs {length} values, got {array.size}')
    return _finite(array, what)


def clock_msg(t: float, classes: Classes = message_class) -> Any:
    """Return a ``rosgraph_msgs/msg/Clock`` holding simulation time ``t`` [s]."""
    return classes('rosgraph_msgs/msg/Clock')(clock=stamp_from_seconds(t, classes))


def clock_seconds(msg: Any) -> float:
    """Return the time [s] a ``rosgraph_msgs/msg/Clock`` holds."""
    return stamp_to_seconds(msg.clock)


@dataclass(frozen=True)
class JointSample:
    """Joint values read from a JointState, in the order of the requested joints."""

    t: float  # header stamp [s]
    position: FloatArray  # θ [rad]
    velocity: FloatArray | None  # θ̇ [rad/s]; None when the message has none
    effort: FloatArray | None  # τ [N m]; None when the message has none


def joint_state_msg(
    t: float,
    names: tuple[str, ...] | list[str],
    position: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    effort: npt.ArrayLike | None = None,
    frame_id: str = BASE_FRAME,
    classes: Classes = message_class,
) -> Any:
    """Return a ``sensor_msgs/msg/JointState`` at time t [s] of the joints ``names``.

    θ [rad] (or θ̂), θ̇ [rad/s] and τ applied [N m] in the order of ``names``; a None velocity
    or effort leaves the field empty. Frame ``base_link``, as ros2_control's
    joint_state_broadcaster.
    """
    n = len(names)
    cls = classes('sensor_msgs/msg/JointState')
    fields = {'position': _vector(position, 'JointState position', n)}
    for key, values in (('velocity', velocity), ('effort', effort)):
        fields[key] = (np.empty(0) if values is None
                       else _vector(values, f'JointState {key}', n))
    return cls(
        header=_header(t, frame_id, classes),
        name=list(names),
        **{key: float64_array(cls, values) for key, values in fields.items()},
    )


def joint_state_arrays(msg: Any, joints: tuple[str, ...] | list[str]) -> JointSample:
    """Read ``joints`` (by name) from a JointState with any order and extra joints.

    Velocity or effort may be empty (→ None). Where a joint has no such interface,
    ros2_control's joint_state_broadcaster writes NaN: all-NaN velocities or efforts of the
    requested joints also read as None. MessageError: duplicate or missing joint, a field
    whose length differs from ``name``, NaN position, or velocity/effort NaN for only some of
    the requested joints.
    """
    names = tuple(msg.name)
    index = _joint_index(names, tuple(joints))
    fields = (as_float64(msg.position), as_float64(msg.velocity), as_float64(msg.effort))
    position = fields[0]
    if position.size != len(names):
        raise MessageError(f'JointState has {len(names)} names but {position.size} positions')
    selected: dict[str, FloatArray | None] = {}
    for key, values in (('velocity', fields[1]), ('effort', fields[2])):
        if values.size not in (0, len(names)):
            raise MessageError(f'JointState has {len(names)} names but {values.size} {key} '
                               'values')
        picked = values[index] if values.size else values  # empty or all NaN: None
        selected[key] = (None if np.count_nonzero(np.isnan(picked)) == picked.size
                         else _finite(picked, f'JointState {key}', joints))
    return JointSample(
        t=stamp_to_seconds(msg.header.stamp),
        position=_finite(position[index], 'JointState position', joints),
        velocity=selected['velocity'],
        effort=selected['effort'],
    )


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


def effort_command_msg(tau: npt.ArrayLike, classes: Classes = message_class) -> Any:
    """Return a ``std_msgs/msg/Float64MultiArray`` τ command [N m], in joint order.

    The layout is empty: ros2_control's JointGroupEffortController ignores it.
    """
    cls = classes('std_msgs/msg/Float64MultiArray')
    layout = classes('std_msgs/msg/MultiArrayLayout')(dim=[], data_offset=0)
    return cls(layout=layout, data=float64_array(cls, _vector(tau, 'effort command')))


def effort_command_array(msg: Any, n_joints: int) -> FloatArray | None:
    """Read τ [N m] from an effort command; None for an all-NaN message ("no command yet").

    MessageError: wrong length (the controller's "command size does not match") or partly NaN.
    """
    data = as_float64(msg.data)
    if data.size != n_joints:
        raise MessageError(f'effort command needs {n_joints} values, got {data.size}')
    if np.isnan(data).all():
        return None
    return _finite(data.copy(), 'effort command')


@dataclass(frozen=True)
class BeamField:
    """Beam deflection sampled along the beam."""

    t: float  # header stamp [s]
    r: FloatArray  # sample points r_k ∈ [0, l] [m]
    u: FloatArray  # deflection u(t, r_k) [m]
    u_dot: FloatArray  # deflection rate ∂u/∂t(t, r_k) [m/s]


def beam_cloud_msg(
    t: float, r: npt.ArrayLike, u: npt.ArrayLike, u_dot: npt.ArrayLike,
    frame_id: str = BEAM_FRAME, classes: Classes = message_class,
) -> Any:
    """Return a ``sensor_msgs/msg/PointCloud2`` of the beam at the points r_k.

    Each point has float32 ``x, y, z`` = (r_k, u(t,r_k), 0) for viewers and float64 ``r``,
    ``u``, ``u_dot`` (exact values) in frame ``beam_root`` (:data:`CLOUD_DTYPE`).
    """
    points = cloud_points(_vector(r, 'beam r'), u, u_dot)
    n = points.shape[-1]
    cls = classes('sensor_msgs/msg/PointCloud2')
    field_cls = classes('sensor_msgs/msg/PointField')
    fields = [field_cls(name=name, offset=offset, datatype=kind, count=1)
              for name, offset, kind in _CLOUD_FIELDS]
    return cls(
        header=_header(t, frame_id, classes), height=1, width=n, fields=fields,
        is_bigendian=False, point_step=CLOUD_DTYPE.itemsize, row_step=CLOUD_DTYPE.itemsize * n,
        data=uint8_array(cls, points.tobytes()), is_dense=True,
    )


def cloud_points(r: npt.ArrayLike, u: npt.ArrayLike,
                 u_dot: npt.ArrayLike) -> npt.NDArray[np.void]:
    """Return the :data:`CLOUD_DTYPE` points at r_k [m] of u [m] and ∂u/∂t [m/s].

    ``r`` has shape (n,); ``u`` and ``u_dot`` (n,) for one cloud, or (K, n) for K clouds.
    MessageError: ``u`` or ``u_dot`` not of n values each, or a value that is not finite.
    """
    r_k = np.asarray(r, dtype=np.float64).reshape(-1)
    u_k, u_dot_k = (np.asarray(a, dtype=np.float64) for a in (u, u_dot))
    for name, values in (('u', u_k), ('u_dot', u_dot_k)):
        if values.ndim not in (1, 2) or values.shape[-1] != r_k.size:
            raise MessageError(f'beam {name} needs {r_k.size} values, got '
                               f'{values.shape[-1] if values.ndim else 1}')
    for name, values in (('r', r_k), ('u', u_k), ('u_dot', u_dot_k)):
        _finite(values, f'beam {name}')
    points = np.zeros(np.broadcast_shapes(u_k.shape, u_dot_k.shape), dtype=CLOUD_DTYPE)
    points['r'], points['u'], points['u_dot'] = r_k, u_k, u_dot_k
    points['x'], points['y'] = points['r'], points['u']
    return points


def beam_cloud_arrays(msg: Any) -> BeamField:
    """Read r, u, ∂u/∂t from a beam PointCloud2 (any layout with float64 r, u, u_dot fields).

    MessageError: missing or non-float64 field, big-endian data, size mismatch, NaN.
    """
    if msg.is_bigendian:
        raise MessageError('beam PointCloud2 is big-endian; expected little-endian')
    offsets = {f.name: (int(f.offset), int(f.datatype)) for f in msg.fields}
    n, step = int(msg.width) * int(msg.height), int(msg.point_step)
    data = np.asarray(msg.data, dtype=np.uint8)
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
    return BeamField(t=stamp_to_seconds(msg.header.stamp), **values)


@dataclass(frozen=True)
class TipSample:
    """Beam tip position in ``beam_root``: (l, u(t,l))."""

    t: float  # header stamp [s]
    length: float  # l [m], the x coordinate
    deflection: float  # u(t, l) [m], the y coordinate


def tip_msg(t: float, length: float, deflection: float, frame_id: str = BEAM_FRAME,
            classes: Classes = message_class) -> Any:
    """Return a ``geometry_msgs/msg/PointStamped`` (l, u(t,l), 0) in ``beam_root``."""
    length_, deflection_ = _vector([length, deflection], 'beam tip', 2)
    point = classes('geometry_msgs/msg/Point')(x=float(length_), y=float(deflection_), z=0.0)
    return classes('geometry_msgs/msg/PointStamped')(header=_header(t, frame_id, classes),
                                                     point=point)


def tip_values(msg: Any) -> TipSample:
    """Read the tip (l, u(t,l)) from a PointStamped; MessageError on NaN."""
    length, deflection = _vector([msg.point.x, msg.point.y], 'beam tip', 2)
    return TipSample(t=stamp_to_seconds(msg.header.stamp), length=float(length),
                     deflection=float(deflection))


@dataclass(frozen=True)
class RootWrench:
    """Beam root loads (signs: module docstring)."""

    t: float  # header stamp [s]
    moment: float  # bending moment EI u''(t,0) [N m] (torque.z)
    shear: float  # shear force EI u'''(t,0) [N] (force.y)


def root_wrench_msg(t: float, moment: float, shear: float, frame_id: str = BEAM_FRAME,
                    classes: Classes = message_class) -> Any:
    """Return a ``geometry_msgs/msg/WrenchStamped`` at t [s] (signs: module docstring).

    torque.z = ``moment`` EI u''(t,0) [N m], force.y = ``shear`` EI u'''(t,0) [N].
    """
    moment_, shear_ = _vector([moment, shear], 'root wrench', 2)
    vector = classes('geometry_msgs/msg/Vector3')
    wrench = classes('geometry_msgs/msg/Wrench')(
        force=vector(x=0.0, y=float(shear_), z=0.0),
        torque=vector(x=0.0, y=0.0, z=float(moment_)),
    )
    return classes('geometry_msgs/msg/WrenchStamped')(header=_header(t, frame_id, classes),
                                                      wrench=wrench)


def root_wrench_values(msg: Any) -> RootWrench:
    """Read (EI u''(0), EI u'''(0)) from a WrenchStamped; MessageError on NaN."""
    moment, shear = _vector([msg.wrench.torque.z, msg.wrench.force.y], 'root wrench', 2)
    return RootWrench(t=stamp_to_seconds(msg.header.stamp), moment=float(moment),
                      shear=float(shear))

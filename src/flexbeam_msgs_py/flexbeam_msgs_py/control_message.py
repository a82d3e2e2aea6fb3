"""The observer → controller link: one stamped message per sample with what eq. 51 reads.

``/flexbeam/estimate/control`` is a ``sensor_msgs/msg/JointState`` stamped with the sample
time: the joints (position θ̂ [rad], velocity dθ̂/dt [rad/s], effort F̂ = F(θ, û''(t,0),
û'''(t,0)) [N m], A16-A18 at the measured θ), then ``beam_mode_1..N`` (q̂_j [m], q̂̇_j [m/s],
effort 0), N = ``beam.modes``. float64 throughout, so the node loop computes the embedded
runner's torques bit for bit; one message keeps one publication and one callback per hop
(docs/ros2.md).
"""

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.conversions import joint_state_msg, stamp_to_seconds
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import as_float64

FloatArray = NDArray[np.float64]

#: Name prefix of the modal entries: ``beam_mode_1`` is q̂_1.
MODE_PREFIX = 'beam_mode_'


@lru_cache(maxsize=8)
def entry_names(joints: tuple[str, ...], n_modes: int) -> tuple[str, ...]:
    """Return the entry names of the control message: the joints, then the N modes."""
    return (*joints, *(f'{MODE_PREFIX}{j}' for j in range(1, n_modes + 1)))


@dataclass(frozen=True)
class ControlEstimate:
    """The estimate fields of one control message."""

    t: float  # sample time [s]
    theta: FloatArray  # θ̂ [rad] (3,)
    dtheta: FloatArray  # dθ̂/dt [rad/s] (3,)
    q: FloatArray  # modal coordinates q̂ [m] (N,)
    dq: FloatArray  # q̂̇ [m/s] (N,)
    joint_load: FloatArray  # F̂ [N m] at the measured θ (3,)


def control_msg(t: float, joints: tuple[str, ...], theta: FloatArray, dtheta: FloatArray,
                joint_load: FloatArray, q: FloatArray, dq: FloatArray) -> Any:
    """Return the control message of one estimate (module docstring for the layout)."""
    n = len(q)
    return joint_state_msg(
        t, entry_names(tuple(joints), n), np.concatenate((theta, q)),
        np.concatenate((dtheta, dq)), np.concatenate((joint_load, np.zeros(n))))


def control_arrays(msg: Any, joints: tuple[str, ...], n_modes: int) -> ControlEstimate:
    """Read a control message of ``joints`` and ``n_modes`` modes.

    MessageError: other entries than `entry_names` (names or order), a field of the wrong
    length, or a value that is not finite.
    """
    names = entry_names(joints, n_modes)
    if tuple(msg.name) != names:
        raise MessageError(f'control message entries {list(msg.name)!r} are not '
                           f'{list(names)!r} (joints, then beam.modes modes)')
    size = len(names)
    position, velocity, effort = (as_float64(msg.position), as_float64(msg.velocity),
                                  as_float64(msg.effort))
    if not position.size == velocity.size == effort.size == size:
        raise MessageError(f'control message has {position.size} positions, {velocity.size} '
                           f'velocities, {effort.size} efforts for {size} entries')
    if not (np.isfinite(position).all() and np.isfinite(velocity).all()
            and np.isfinite(effort[:3]).all()):
        raise MessageError('control message has a value that is not finite')
    k = len(joints)
    return ControlEstimate(t=stamp_to_seconds(msg.header.stamp), theta=position[:k],
                           dtheta=velocity[:k], q=position[k:], dq=velocity[k:],
                           joint_load=effort[:k])

"""The topic contract: default names, message types, frames and QoS (issue 4).

Names are relative (no leading slash), so a node's namespace and ``--ros-args -r`` remapping
apply; in the root namespace they resolve to the names of the table in the README
(``joint_states`` → ``/joint_states``). Bags record the resolved name (:func:`absolute`).
"""

from dataclasses import dataclass
from typing import Literal

from flexbeam_msgs_py.qos import CLOCK, DEFAULT, QosProfile

#: Frame of the beam fields: origin at the clamp, x along the undeformed beam, y transverse
#: (the deflection u(t,r) is along +y), z out of the vertical plane.
BEAM_FRAME = 'beam_root'
#: Frame of the arm base (joint 1 at the origin, Y up); JointState carries it, as
#: ros2_control's joint_state_broadcaster does.
BASE_FRAME = 'base_link'
#: Default joint names (parameter ``joints``), in the order of θ.
JOINT_NAMES = ('joint1', 'joint2', 'joint3')


@dataclass(frozen=True)
class Topic:
    """One topic of the contract."""

    name: str  # default relative name
    type: str  # e.g. sensor_msgs/msg/JointState
    qos: QosProfile  # offered (and requested)
    rate: Literal['full', 'field']  # every period (sim.rate_hz) or at sim.field_rate_hz
    description: str  # for the README table


JOINT_STATES = Topic('joint_states', 'sensor_msgs/msg/JointState', DEFAULT, 'full',
                     'θ as position, θ̇ as velocity, τ applied as effort; names joint1..3')
EFFORT_COMMAND = Topic('effort_controller/commands', 'std_msgs/msg/Float64MultiArray', DEFAULT,
                       'full', 'τ command in joint order (a JointGroupEffortController)')
CLOCK_TOPIC = Topic('clock', 'rosgraph_msgs/msg/Clock', CLOCK, 'full', 'simulation time')
TRUTH_BEAM = Topic('flexbeam/truth/beam', 'sensor_msgs/msg/PointCloud2', DEFAULT, 'field',
                   'true u(t,r_k), ∂u/∂t(t,r_k) at beam.sample_points points, frame beam_root')
ESTIMATE_BEAM = Topic('flexbeam/estimate/beam', 'sensor_msgs/msg/PointCloud2', DEFAULT,
                      'field', 'observer û(t,r_k), ∂û/∂t(t,r_k), frame beam_root')
TRUTH_TIP = Topic('flexbeam/truth/tip', 'geometry_msgs/msg/PointStamped', DEFAULT, 'field',
                  'true tip (l, u(t,l), 0), frame beam_root')
ESTIMATE_TIP = Topic('flexbeam/estimate/tip', 'geometry_msgs/msg/PointStamped', DEFAULT,
                     'field', 'observer tip (l, û(t,l), 0), frame beam_root')
TRUTH_ROOT_WRENCH = Topic('flexbeam/truth/root_wrench', 'geometry_msgs/msg/WrenchStamped',
                          DEFAULT, 'field',
                          'true root loads: torque.z = EI u″(t,0), force.y = EI u‴(t,0)')
ESTIMATE_ROOT_WRENCH = Topic('flexbeam/estimate/root_wrench', 'geometry_msgs/msg/WrenchStamped',
                             DEFAULT, 'field', 'observer root loads EI û″(t,0), EI û‴(t,0)')
ESTIMATE_JOINT_STATES = Topic('flexbeam/estimate/joint_states', 'sensor_msgs/msg/JointState',
                              DEFAULT, 'full', 'observer θ̂ as position, dθ̂/dt as velocity')
ESTIMATE_CONTROL = Topic('flexbeam/estimate/control', 'sensor_msgs/msg/JointState', DEFAULT,
                         'full', 'observer → controller, one per sample: joint1..3 θ̂, dθ̂/dt, '
                         'F̂; beam_mode_1..N q̂, q̂̇ (flexbeam_msgs_py.control_message)')

#: Every topic of the contract, in the README table's order. `ESTIMATE_CONTROL` is not one:
#: it is the nodes' internal link (``flexbeam sil`` passes the estimate in memory).
TOPICS: tuple[Topic, ...] = (
    JOINT_STATES, EFFORT_COMMAND, CLOCK_TOPIC, TRUTH_BEAM, ESTIMATE_BEAM, TRUTH_TIP,
    ESTIMATE_TIP, TRUTH_ROOT_WRENCH, ESTIMATE_ROOT_WRENCH, ESTIMATE_JOINT_STATES,
)


def absolute(name: str, namespace: str = '/') -> str:
    """Resolve a relative name in ``namespace`` as ROS 2 does (``a/b`` → ``/a/b``)."""
    if name.startswith('/'):
        return name
    return namespace.rstrip('/') + '/' + name


def by_name(name: str) -> Topic:
    """Return the contract topic with this relative or absolute default name."""
    for topic in TOPICS:
        if name in (topic.name, absolute(topic.name)):
            return topic
    raise KeyError(f'no contract topic named {name!r}')

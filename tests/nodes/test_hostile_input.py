"""Random malformed and hostile messages into the observer and controller nodes (issue 6).

Whatever comes in, no exception escapes a callback, and every published torque is finite and
within ``controller.torque_limits``. Hypothesis draws the messages (derandomised in CI by the
``ci`` profile of tests/conftest.py).
"""

from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from node_helpers import ros_args
import numpy as np
import rclpy
import ros_double

from flexbeam_controller.controller_node import ControllerNode
from flexbeam_msgs_py.conversions import (
    beam_cloud_msg,
    effort_command_array,
    root_wrench_msg,
    stamp_from_ns,
)
from flexbeam_msgs_py.messages import message_class
from flexbeam_observer.observer_node import ObserverNode

NAMES = st.sampled_from(['joint1', 'joint2', 'joint3', 'gripper', ''])
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10.0, max_value=10.0),
)
ARRAYS = st.lists(VALUES, min_size=0, max_size=5)
STAMPS = st.integers(min_value=0, max_value=3_000_000_000)


@st.composite
def joint_states(draw: Any) -> Any:
    cls = message_class('sensor_msgs/msg/JointState')
    header = message_class('std_msgs/msg/Header')(stamp=stamp_from_ns(draw(STAMPS)),
                                                  frame_id='base_link')
    return cls(header=header, name=draw(st.lists(NAMES, max_size=5)),
               position=np.array(draw(ARRAYS), dtype=np.float64),
               velocity=np.array(draw(ARRAYS), dtype=np.float64),
               effort=np.array(draw(ARRAYS), dtype=np.float64))


@st.composite
def estimate_messages(draw: Any) -> tuple[str, Any]:
    t = draw(STAMPS) * 1e-9
    kind = draw(st.sampled_from(['joint_states', 'root_wrench', 'beam']))
    if kind == 'joint_states':
        return '/flexbeam/estimate/joint_states', draw(joint_states())
    if kind == 'root_wrench':
        msg = root_wrench_msg(t, 0.0, 0.0)
        msg.wrench.torque.z = draw(VALUES)
        msg.wrench.force.y = draw(VALUES)
        return '/flexbeam/estimate/root_wrench', msg
    n = draw(st.integers(min_value=0, max_value=25))
    msg = beam_cloud_msg(t, np.linspace(0.0, 1.0, n), np.zeros(n), np.zeros(n))
    if n and draw(st.booleans()):
        msg.data = msg.data[: draw(st.integers(min_value=0, max_value=len(msg.data) - 1))]
    return '/flexbeam/estimate/beam', msg


def _fresh(node_class: Any) -> Any:
    ros_double.reset()
    rclpy.init(args=ros_args('beam.modes:=2'))
    return node_class()


SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(st.lists(joint_states(), min_size=1, max_size=8))
def test_observer_node_survives_hostile_joint_states(messages: list[Any]) -> None:
    node = _fresh(ObserverNode)
    for msg in messages:
        ros_double.inject('/joint_states', msg)
        ros_double.spin_until_idle()
    for msg in ros_double.published('/flexbeam/estimate/joint_states'):
        assert np.all(np.isfinite(msg.position))
    assert node.guard.accepted + node.guard.dropped >= len(messages) - 1
    rclpy.try_shutdown()


@SETTINGS
@given(st.lists(st.one_of(joint_states().map(lambda m: ('/joint_states', m)),
                          estimate_messages()), min_size=1, max_size=12))
def test_controller_node_never_commands_a_bad_torque(messages: list[tuple[str, Any]]) -> None:
    node = _fresh(ControllerNode)
    for topic, msg in messages:
        ros_double.inject(topic, msg)
        ros_double.spin_until_idle()
        ros_double.advance(0.03)  # lets the watchdog timer run as well
        ros_double.spin_until_idle()
    limits = node.controller.limits
    for msg in ros_double.published('/effort_controller/commands'):
        tau = effort_command_array(msg, 3)
        assert tau is not None
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= limits)
    rclpy.try_shutdown()

"""The observer node through the rclpy double: joints by name, torque source, bad samples."""

from typing import Any

import numpy as np
import pytest
import ros_double

from flexbeam_msgs_py.control_message import control_arrays
from flexbeam_msgs_py.conversions import (
    beam_cloud_arrays,
    effort_command_msg,
    joint_state_arrays,
    joint_state_msg,
    root_wrench_values,
)
from flexbeam_msgs_py.messages import message_class
from flexbeam_observer.observer import Observer
from flexbeam_observer.observer_node import ObserverNode
from flexbeam_sim.model import ArmBeamModel, ModelParams

# A viewer reads every topic: the nodes publish only what has a reader.
pytestmark = pytest.mark.usefixtures('viewers')

JOINTS = ('joint1', 'joint2', 'joint3')
THETA = np.array([2.2, 1.7, 0.2])


def _sample(k: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    t = k * 1e-3
    theta = THETA + 0.01 * np.sin([t, 2 * t, 3 * t])
    return t, theta, np.array([0.01, 0.02, 0.03]) * np.cos(t), np.array([-100.0, -40.0, -4.0])


def _shuffled(t: float, theta: np.ndarray, dtheta: np.ndarray, effort: np.ndarray) -> Any:
    # Another order and an extra joint, as a driver with a gripper publishes them.
    order = [2, 0, 1]
    return joint_state_msg(t, ['joint3', 'gripper', 'joint1', 'joint2'],
                           np.insert(theta[order], 1, 0.5), np.insert(dtheta[order], 1, 0.0),
                           np.insert(effort[order], 1, 0.0))


def _raw(t: float, names: list[str], position: list[float]) -> Any:
    cls = message_class('sensor_msgs/msg/JointState')
    msg = joint_state_msg(t, JOINTS, THETA)
    return cls(header=msg.header, name=names, position=np.array(position), velocity=np.empty(0),
               effort=np.array([0.0] * len(position)))


def test_estimates_equal_the_observer_core_with_joints_picked_by_name(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ObserverNode()
    params = node.base.params
    core = Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')), params)
    for k in range(12):
        t, theta, dtheta, effort = _sample(k)
        msg = _shuffled(t, theta, dtheta, effort)
        ros_double.inject('/joint_states', msg)
        ros_double.spin_until_idle()
        # The core gets what the message carries (the stamp is whole nanoseconds).
        decoded = joint_state_arrays(msg, JOINTS)
        expected = core.update(decoded.t, theta, dtheta, effort)
        got = joint_state_arrays(ros_double.published('/flexbeam/estimate/joint_states')[-1],
                                 JOINTS)
        assert got.t == pytest.approx(t, abs=1e-12)
        np.testing.assert_array_equal(got.position, expected.theta)
        np.testing.assert_array_equal(got.velocity, expected.dtheta)
        # The controller's link, bit for bit what the core estimated.
        control = control_arrays(ros_double.published('/flexbeam/estimate/control')[-1],
                                 JOINTS, 2)
        assert control.t == got.t
        for name in ('theta', 'dtheta', 'q', 'dq', 'joint_load'):
            np.testing.assert_array_equal(getattr(control, name), getattr(expected, name))
        if k % 10 == 0:
            wrench = root_wrench_values(
                ros_double.published('/flexbeam/estimate/root_wrench')[-1])
            assert (wrench.moment, wrench.shear) == (expected.root_moment, expected.root_shear)
            field = beam_cloud_arrays(ros_double.published('/flexbeam/estimate/beam')[-1])
            np.testing.assert_array_equal(field.u, expected.deflection(field.r))
    # Every sample: the control link and the joint states; root wrench, beam, tip and the
    # marker at the field rate (t = 0 and 10 ms).
    assert len(ros_double.published('/flexbeam/estimate/control')) == 12
    assert len(ros_double.published('/flexbeam/estimate/joint_states')) == 12
    assert len(ros_double.published('/flexbeam/estimate/beam')) == 2
    assert len(ros_double.published('/flexbeam/estimate/root_wrench')) == 2
    assert len(ros_double.published('/flexbeam/estimate/tip')) == 2
    assert [m.markers[0].ns for m in ros_double.published('/flexbeam/beam_markers')] == [
        'estimate', 'estimate']
    assert ros_double.warnings('observer') == []


def test_torque_from_the_command_topic(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'observer.torque_source:=command')
    node = ObserverNode()
    params = node.base.params
    core = Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')), params)
    command = np.array([-90.0, -35.0, -3.0])
    for k in range(4):
        t, theta, dtheta, _ = _sample(k)
        # A driver without an effort interface: NaN effort, as joint_state_broadcaster sends.
        msg = joint_state_msg(t, JOINTS, theta, dtheta)
        msg.effort = np.full(3, np.nan)
        ros_double.inject('/joint_states', msg)
        ros_double.spin_until_idle()
        decoded = joint_state_arrays(msg, JOINTS)
        expected = core.update(decoded.t, theta, dtheta, command if k else np.zeros(3))
        if k == 0:
            ros_double.inject('/effort_controller/commands', effort_command_msg(command))
            ros_double.spin_until_idle()
    got = joint_state_arrays(ros_double.published('/flexbeam/estimate/joint_states')[-1], JOINTS)
    np.testing.assert_array_equal(got.position, expected.theta)
    assert ros_double.warnings('observer') == []


@pytest.mark.parametrize(('bad', 'reason'), [
    (lambda t: _raw(t, list(JOINTS), [2.2, np.nan, 0.2]), 'non_finite'),
    (lambda t: _raw(t, list(JOINTS), [2.2, 1.7]), 'wrong_length'),
    (lambda t: _raw(t, ['joint1', 'joint2'], [2.2, 1.7]), 'missing_joint'),
    (lambda t: _raw(t, ['joint1', 'joint1', 'joint3'], [2.2, 1.7, 0.2]), 'duplicate_joint'),
    (lambda t: joint_state_msg(t - 1e-3, JOINTS, THETA, np.zeros(3), np.zeros(3)),
     'time_repeated'),
])
def test_bad_samples_are_dropped_with_a_warning_and_the_node_keeps_running(
        bad: Any, reason: str, start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ObserverNode()
    ros_double.inject('/joint_states', joint_state_msg(0.0, JOINTS, THETA, np.zeros(3),
                                                       np.zeros(3)))
    ros_double.spin_until_idle()
    for _ in range(3):
        ros_double.inject('/joint_states', bad(1e-3))
    ros_double.spin_until_idle()
    assert node.guard.dropped == 3
    assert node.guard.counts[reason] == 3
    warnings = ros_double.warnings('observer')
    assert len(warnings) == 1  # rate-limited: once per input.warn_interval
    assert reason in warnings[0]
    # The next good sample is used.
    ros_double.inject('/joint_states', joint_state_msg(1e-3, JOINTS, THETA, np.zeros(3),
                                                       np.zeros(3)))
    ros_double.spin_until_idle()
    assert len(ros_double.published('/flexbeam/estimate/joint_states')) == 2


def test_missing_effort_with_torque_source_effort_is_explained(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ObserverNode()
    ros_double.inject('/joint_states', joint_state_msg(0.0, JOINTS, THETA, np.zeros(3)))
    ros_double.spin_until_idle()
    assert node.guard.dropped == 1
    assert 'observer.torque_source: command' in ros_double.warnings('observer')[0]


def test_injection_gains_change_at_run_time_without_a_restart(start_ros: Any) -> None:
    from rclpy.parameter import Parameter

    start_ros('beam.modes:=2')
    node = ObserverNode()
    for k in range(3):
        t, theta, dtheta, effort = _sample(k)
        ros_double.inject('/joint_states', joint_state_msg(t, JOINTS, theta, dtheta, effort))
        ros_double.spin_until_idle()
    state = node.observer.state
    result = node.base.node.set_parameters([Parameter('observer.kp', value=[30.0, 20.0, 9.0])])
    assert result[0].successful, result[0].reason
    np.testing.assert_array_equal(node.observer.config.kp, [30.0, 20.0, 9.0])
    np.testing.assert_array_equal(node.observer.state, state)  # continues, no restart
    rejected = node.base.node.set_parameters([Parameter('observer.kd', value=[-1.0, 1.0, 1.0])])
    assert not rejected[0].successful
    assert 'must be >= 0' in rejected[0].reason
    t, theta, dtheta, effort = _sample(3)
    ros_double.inject('/joint_states', joint_state_msg(t, JOINTS, theta, dtheta, effort))
    ros_double.spin_until_idle()
    assert len(ros_double.published('/flexbeam/estimate/joint_states')) == 4


def test_outputs_carry_the_samples_own_stamp_to_the_nanosecond(start_ros: Any) -> None:
    # A driver stamps with wall time (~1.8e9 s): float64 seconds have 238 ns steps there, so
    # a stamp rebuilt from t would not pair with its sample in the controller.
    start_ros('beam.modes:=2')
    ObserverNode()
    for k in range(12):
        _, theta, dtheta, effort = _sample(k)
        msg = joint_state_msg(0.0, JOINTS, theta, dtheta, effort)
        msg.header.stamp.sec = 1_798_205_117
        msg.header.stamp.nanosec = 565_123_457 + k * 2_000_000
        ros_double.inject('/joint_states', msg)
        ros_double.spin_until_idle()
        for topic in ('/flexbeam/estimate/control', '/flexbeam/estimate/joint_states'):
            out = ros_double.published(topic)[-1].header.stamp
            assert (out.sec, out.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    # The field topics every 10 ms of sample time (sim.field_rate_hz): samples 0, 5 and 10
    # of a 500 Hz driver, whose stamps are not multiples of 10 ms.
    wrench = ros_double.published('/flexbeam/estimate/root_wrench')
    assert [m.header.stamp.nanosec for m in wrench] == [565_123_457 + k * 2_000_000
                                                        for k in (0, 5, 10)]

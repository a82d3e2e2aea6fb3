"""The controller node through the rclpy double: eq. 51 from the control link, watchdog."""

import copy
from typing import Any

import numpy as np
import pytest
import ros_double

from flexbeam_controller.controller import Controller
from flexbeam_controller.controller_node import ControllerNode
from flexbeam_msgs_py.control_message import control_msg
from flexbeam_msgs_py.conversions import effort_command_array, joint_state_arrays, joint_state_msg
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

JOINTS = ('joint1', 'joint2', 'joint3')
THETA = np.array([2.2, 1.7, 0.2])


def _estimates(params: Any, samples: int) -> list[tuple[Any, Any]]:
    """(JointState, Estimate) pairs from the observer core on a slowly moving arm."""
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    observer = Observer(model, params)
    pairs = []
    for k in range(samples):
        t = k * 1e-3
        theta = THETA + 0.02 * np.sin([3 * t, 5 * t, 7 * t])
        dtheta = np.array([0.06, 0.1, 0.14]) * np.cos([3 * t, 5 * t, 7 * t])
        msg = joint_state_msg(t, JOINTS, theta, dtheta, np.array([-100.0, -40.0, -4.0]))
        sample = joint_state_arrays(msg, JOINTS)
        pairs.append((msg, observer.update(sample.t, sample.position, sample.velocity,
                                           sample.effort)))
    return pairs


def _estimate_messages(estimate: Any) -> list[tuple[str, Any]]:
    return [('/flexbeam/estimate/control',
             control_msg(estimate.t, JOINTS, estimate.theta, estimate.dtheta,
                         estimate.joint_load, estimate.q, estimate.dq))]


@pytest.mark.parametrize('estimate_first', [False, True])
def test_one_command_per_sample_equal_to_eq_51(estimate_first: bool, start_ros: Any) -> None:
    start_ros('beam.modes:=4')
    node = ControllerNode()
    params = node.base.params
    reference = Controller(ArmBeamModel(ModelParams.from_parameters(params, 'observer')), params)
    pairs = _estimates(params, 8)
    for msg, estimate in pairs:
        estimate_msgs = _estimate_messages(estimate)
        ordered = ([*estimate_msgs, ('/joint_states', msg)] if estimate_first
                   else [('/joint_states', msg), *estimate_msgs])
        for topic, m in ordered:
            ros_double.inject(topic, m)
        ros_double.spin_until_idle()
    commands = [effort_command_array(m, 3)
                for m in ros_double.published('/effort_controller/commands')]
    assert len(commands) == len(pairs)
    for command, (msg, estimate) in zip(commands, pairs, strict=True):
        sample = joint_state_arrays(msg, JOINTS)
        # All samples carry the same effort, so "the previous sample's effort" is that one.
        expected = reference.torque(estimate, sample.position, sample.velocity, t=sample.t,
                                    estimate_torque=sample.effort)
        np.testing.assert_allclose(command, expected, rtol=1e-9, atol=1e-9)
    assert ros_double.warnings('controller') == []


def test_watchdog_publishes_gravity_only_and_warns_once_a_second(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ControllerNode()
    # Joint states keep coming, 10 ms apart, stamped with the node clock (wall time here, as
    # a real driver stamps them); the observer is silent.
    for _ in range(300):
        now = ros_double.graph().now_ns * 1e-9
        ros_double.inject('/joint_states', joint_state_msg(now, JOINTS, THETA, np.zeros(3)))
        ros_double.spin_until_idle()
        ros_double.advance(0.01)  # 3 s of wall time in all
    commands = ros_double.published('/effort_controller/commands')
    # Within controller.timeout = 0.05 s of the first sample it waits for the estimate (6
    # samples: 0 to 50 ms), then answers every sample with G(θ) only.
    assert len(commands) == 300 - 6
    gravity = node.controller.gravity_torque(THETA)
    for msg in commands:
        np.testing.assert_array_equal(effort_command_array(msg, 3), gravity)
    warnings = ros_double.warnings('controller')
    assert 3 <= len(warnings) <= 4  # throttled to one a second
    assert 'gravity torque' in warnings[0]
    assert node.watchdog.expiries == 1


def test_watchdog_timer_publishes_when_nothing_comes(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ControllerNode()
    now = ros_double.graph().now_ns * 1e-9
    ros_double.inject('/joint_states', joint_state_msg(now, JOINTS, THETA, np.zeros(3)))
    ros_double.spin_until_idle()
    assert ros_double.published('/effort_controller/commands') == []
    # A slow machine may stall a simulated loop for a while: no answer within 1 s of steady time.
    ros_double.run_for(0.99, step=0.005)
    assert ros_double.published('/effort_controller/commands') == []
    ros_double.run_for(1.1, step=0.005)  # then G(θ), and again while nothing comes
    commands = ros_double.published('/effort_controller/commands')
    assert len(commands) >= 2
    np.testing.assert_array_equal(effort_command_array(commands[-1], 3),
                                  node.controller.gravity_torque(THETA))


def test_gravity_torque_is_clamped_to_the_limits(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'controller.torque_limits:=[10.0, 10.0, 1.0]')
    ControllerNode()
    for k in range(60):
        ros_double.inject('/joint_states', joint_state_msg(k * 1e-3, JOINTS, THETA,
                                                           np.zeros(3)))
        ros_double.spin_until_idle()
    command = effort_command_array(ros_double.published('/effort_controller/commands')[-1], 3)
    assert np.all(np.abs(command) <= [10.0, 10.0, 1.0])


@pytest.mark.parametrize('spoil', ['nan', 'names', 'length'])
def test_bad_estimate_messages_are_dropped(spoil: str, start_ros: Any) -> None:
    start_ros('beam.modes:=4')
    node = ControllerNode()
    msg, estimate = _estimates(node.base.params, 1)[0]
    [(topic, bad)] = _estimate_messages(estimate)
    if spoil == 'nan':
        bad.position[4] = float('nan')
    elif spoil == 'names':
        bad.name = [*JOINTS, 'beam_mode_1', 'beam_mode_2', 'beam_mode_3']
        bad.position, bad.velocity, bad.effort = (a[:6] for a in (bad.position, bad.velocity,
                                                                  bad.effort))
    else:
        bad.velocity = bad.velocity[:-1]
    ros_double.inject(topic, bad)
    ros_double.inject('/joint_states', msg)
    ros_double.spin_until_idle()
    assert ros_double.published('/effort_controller/commands') == []
    assert node.guard_estimate.dropped == 1
    assert len(ros_double.warnings('controller')) == 1
    # The good estimate of the same sample still gives the command.
    for topic, m in _estimate_messages(estimate):
        ros_double.inject(topic, m)
    ros_double.spin_until_idle()
    assert len(ros_double.published('/effort_controller/commands')) == 1


def _run_with_estimates(node: ControllerNode, pairs: list[tuple[Any, Any]],
                        delivered: Any) -> list[str]:
    """Feed each sample, its estimate messages only where ``delivered(t)``; label each command.

    Returns 'law' or 'gravity' per command, checked against eq. 51 on the same estimate or
    against G(θ), in the order published.
    """
    params = node.base.params
    reference = Controller(ArmBeamModel(ModelParams.from_parameters(params, 'observer')), params)
    labels = []
    for msg, estimate in pairs:
        before = len(ros_double.published('/effort_controller/commands'))
        ros_double.inject('/joint_states', msg)
        ros_double.spin_until_idle()
        if delivered(estimate.t):
            for topic, m in _estimate_messages(estimate):
                ros_double.inject(topic, m)
            ros_double.spin_until_idle()
        ros_double.advance(1e-3)  # steady time moves with the samples (no timer fires)
        commands = ros_double.published('/effort_controller/commands')[before:]
        assert len(commands) <= 1  # never two answers to one sample
        if not commands:
            labels.append('none')
            continue
        sample = joint_state_arrays(msg, JOINTS)
        command = effort_command_array(commands[0], 3)
        # The law has state (the k3 filter): it advances only on the samples it answered.
        trial = copy.deepcopy(reference)
        law = trial.torque(estimate, sample.position, sample.velocity, t=sample.t,
                           estimate_torque=sample.effort)
        if np.allclose(command, law, rtol=1e-9, atol=1e-9):
            reference = trial
            labels.append('law')
        else:
            np.testing.assert_array_equal(command, node.controller.gravity_torque(
                sample.position))
            labels.append('gravity')
    return labels


def test_law_from_the_first_sample_when_the_observer_is_up_first(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ControllerNode()
    labels = _run_with_estimates(node, _estimates(node.base.params, 200), lambda t: True)
    assert labels == ['law'] * 200
    assert node.watchdog.expiries == 0


def test_law_resumes_when_the_observer_starts_after_the_driver(start_ros: Any) -> None:
    # The driver publishes for 0.3 s (3 s on a real bring-up) before any estimate comes.
    start_ros('beam.modes:=2')
    node = ControllerNode()
    labels = _run_with_estimates(node, _estimates(node.base.params, 500), lambda t: t >= 0.3)
    # Samples 0-50 ms wait for the estimate that never comes; then G(θ) up to 0.3 s (that
    # sample is answered on arrival, before its estimate comes); the law from the next one on.
    assert labels[:51] == ['none'] * 51
    assert labels[51:301] == ['gravity'] * 250
    assert labels[301:] == ['law'] * 199
    assert node.watchdog.expiries == 1


def test_law_resumes_after_a_100_ms_estimate_gap(start_ros: Any) -> None:
    start_ros('beam.modes:=2')
    node = ControllerNode()
    pairs = _estimates(node.base.params, 400)
    labels = _run_with_estimates(node, pairs, lambda t: not 0.1 <= t < 0.2)
    # Last estimate at 0.099 s: samples to 0.149 s wait, later ones get G(θ) at once.
    assert labels[:100] == ['law'] * 100
    assert labels[100:150] == ['none'] * 50
    assert labels[150:201] == ['gravity'] * 51
    assert labels[201:] == ['law'] * 199
    assert node.watchdog.expiries == 1
    assert any('resumed' in r.message for r in ros_double.graph().logs)


def _feed_tip(node: ControllerNode, tip: Any, seconds: float, rate: float) -> None:
    """Samples at ``rate`` with control messages whose q̂ puts û(t,l) = tip(t) (mode 1 only)."""
    model = node.model
    phi_tip = float(model.shape_matrix(np.array([model.params.beam_length]))[0, 0])
    n = model.n_modes
    for k in range(round(seconds * rate)):
        t = k / rate
        q = np.zeros(n)
        q[0] = tip(t) / phi_tip
        ros_double.inject('/joint_states', joint_state_msg(t, JOINTS, THETA, np.zeros(3)))
        ros_double.inject('/flexbeam/estimate/control', control_msg(
            t, JOINTS, THETA, np.zeros(3), np.zeros(3), q, np.zeros(n)))
        ros_double.spin_until_idle()


def test_sustained_growth_of_the_estimated_tip_is_said_once(start_ros: Any) -> None:
    # |û(t,l)| from 2 mm ×4.5 per second: risen in two 1 s windows by ×20, growth from t = 0.
    start_ros('beam.modes:=2', 'sim.rate_hz:=100.0', 'sim.field_rate_hz:=100.0')
    node = ControllerNode()
    _feed_tip(node, lambda t: 2e-3 * np.exp(1.5 * t) * np.cos(2 * np.pi * 5 * t), 5.0, 100.0)
    growth = [w for w in ros_double.warnings('controller') if 'sustained growth' in w]
    assert len(growth) == 1
    assert growth[0].startswith('sustained growth of |û(t,l)| from t = 0 s')
    assert node.summary().endswith('; sustained growth of |û(t,l)| from t = 0 s (detected at '
                                   '3 s)')
    assert node.law_commands == 500  # the run goes on


def test_a_decaying_estimated_tip_is_no_growth(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.rate_hz:=100.0', 'sim.field_rate_hz:=100.0')
    node = ControllerNode()
    _feed_tip(node, lambda t: 0.05 * np.exp(-1.0 * t) * np.cos(2 * np.pi * 5 * t), 8.0, 100.0)
    assert not any('growth' in w for w in ros_double.warnings('controller'))
    assert 'growth' not in node.summary()
    assert node.growth.event is None

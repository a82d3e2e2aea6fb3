"""The plant node through the rclpy double: what it publishes, pacing, commands, bad input."""

from typing import Any

import numpy as np
import pytest
import ros_double

from flexbeam_msgs_py.conversions import (
    beam_cloud_arrays,
    effort_command_msg,
    joint_state_arrays,
    root_wrench_values,
    stamp_to_ns,
)
from flexbeam_msgs_py.messages import message_class
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant
from flexbeam_sim.plant_node import PlantNode

# A viewer reads every topic: the nodes publish only what has a reader.
pytestmark = pytest.mark.usefixtures('viewers')

JOINTS = ('joint1', 'joint2', 'joint3')


def _bad_command(data: list[float]) -> Any:
    cls = message_class('std_msgs/msg/Float64MultiArray')
    layout = message_class('std_msgs/msg/MultiArrayLayout')(dim=[], data_offset=0)
    return cls(layout=layout, data=np.array(data, dtype=np.float64))


def test_publishes_clock_joint_states_and_truth_at_their_rates(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0')
    node = PlantNode()
    ros_double.spin_until(lambda: node.plant.t >= 0.0205)
    clock = ros_double.published('/clock')
    joints = ros_double.published('/joint_states')
    beams = ros_double.published('/flexbeam/truth/beam')
    # One /clock and one /joint_states per period at t_k = k/1000 s, from t_0 = 0.
    assert len(clock) == len(joints) == 21
    assert [stamp_to_ns(m.clock) for m in clock] == [k * 1_000_000 for k in range(21)]
    assert [stamp_to_ns(m.header.stamp) for m in joints] == [k * 1_000_000 for k in range(21)]
    # Field topics every sim.rate_hz / sim.field_rate_hz = 10 periods: t = 0, 10, 20 ms.
    assert [stamp_to_ns(m.header.stamp) for m in beams] == [0, 10_000_000, 20_000_000]
    assert len(ros_double.published('/flexbeam/truth/tip')) == 3
    assert len(ros_double.published('/flexbeam/truth/root_wrench')) == 3
    markers = ros_double.published('/flexbeam/beam_markers')
    assert [m.markers[0].ns for m in markers] == ['truth'] * 3
    first = joint_state_arrays(joints[0], JOINTS)
    np.testing.assert_array_equal(first.position, [2.2, 1.7, 0.2])  # sim.initial_positions
    np.testing.assert_array_equal(first.effort, [0.0, 0.0, 0.0])  # no command: zero torque
    assert list(joints[0].name) == list(JOINTS)
    assert joints[0].header.frame_id == 'base_link'
    assert beams[0].header.frame_id == 'beam_root'
    assert beam_cloud_arrays(beams[0]).r.size == 21  # beam.sample_points


def test_messages_equal_the_plant_core_stepped_alike(start_ros: Any) -> None:
    # The node is wiring: its JointState and truth equal a Plant stepped with the same torque.
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0', 'sim.no_command_torque:=gravity')
    node = PlantNode()
    ros_double.spin_until(lambda: node.plant.t >= 0.0105)
    params = node.base.params
    model = ArmBeamModel(ModelParams.from_parameters(params))
    plant = Plant.from_parameters(params, model)
    for k, msg in enumerate(ros_double.published('/joint_states')[:11]):
        sample = joint_state_arrays(msg, JOINTS)
        t, theta, dtheta = plant.measurement()
        gravity = model.G(theta)  # sim.no_command_torque: gravity (paper model: no beam weight)
        assert sample.t == pytest.approx(t, abs=1e-12)  # stamps are whole nanoseconds
        np.testing.assert_array_equal(sample.position, theta)
        np.testing.assert_array_equal(sample.velocity, dtheta)
        np.testing.assert_array_equal(sample.effort, gravity)
        if k == 10:
            truth = plant.truth(np.linspace(0.0, 1.0, 21))
            wrench = root_wrench_values(ros_double.published('/flexbeam/truth/root_wrench')[1])
            assert wrench.t == truth.t
            assert wrench.moment == truth.root_moment
            assert wrench.shear == truth.root_shear
        plant.step(gravity)


@pytest.mark.parametrize('factor', [0.5, 1.0, 2.0])
def test_real_time_factor_paces_simulated_time(factor: float, start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0', f'sim.real_time_factor:={factor}')
    node = PlantNode()
    ros_double.run_for(0.1)  # 100 ms of steady time
    # First period at the first 5 ms tick, then factor * elapsed / 1 ms more (to one period).
    expected = factor * (0.1 - 0.005) / 1e-3 + 1
    assert abs(node.plant.t / 1e-3 - expected) <= 1.0


def test_lockstep_steps_once_per_command(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0', 'sim.real_time_factor:=0.0')
    node = PlantNode()
    ros_double.run_for(0.5)
    assert len(ros_double.published('/joint_states')) == 1  # waits for the controller
    for k in range(5):
        ros_double.inject('/effort_controller/commands', effort_command_msg([1.0, 2.0, k]))
        ros_double.spin_until_idle()
    states = ros_double.published('/joint_states')
    assert len(states) == 6
    # The command answering the state at t_k is held from t_{k+1}: effort of state k+1.
    np.testing.assert_array_equal(joint_state_arrays(states[3], JOINTS).effort, [1.0, 2.0, 2.0])
    assert node.pacer.timeouts == 0
    ros_double.run_for(1.06)  # no command for 1 s (+ a 50 ms lockstep tick): it steps anyway
    assert node.pacer.timeouts == 1
    assert len(ros_double.published('/joint_states')) == 7


def test_holds_the_last_command(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0')
    node = PlantNode()
    ros_double.inject('/effort_controller/commands', effort_command_msg([3.0, -2.0, 1.0]))
    ros_double.spin_until(lambda: node.plant.t >= 0.0155)
    efforts = [joint_state_arrays(m, JOINTS).effort for m in ros_double.published('/joint_states')]
    assert all(np.array_equal(e, [3.0, -2.0, 1.0]) for e in efforts[1:])


@pytest.mark.parametrize(('data', 'reason'), [
    ([1.0, float('nan'), 0.0], 'non_finite'),
    ([1.0, 2.0], 'wrong_length'),
    ([1.0, 2.0, 3.0, 4.0], 'wrong_length'),
    ([float('inf'), 0.0, 0.0], 'non_finite'),
])
def test_bad_commands_are_dropped_with_a_warning(data: list[float], reason: str,
                                                 start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0')
    node = PlantNode()
    ros_double.inject('/effort_controller/commands', effort_command_msg([3.0, -2.0, 1.0]))
    for _ in range(3):
        ros_double.inject('/effort_controller/commands', _bad_command(data))
    ros_double.spin_until(lambda: node.plant.t >= 0.0105)
    # Counted three times, warned once (rate-limited), the good command still held.
    assert sum(node.command_guard.counts.values()) == 3
    warnings = ros_double.warnings('plant')
    assert len(warnings) == 1
    assert 'effort_controller/commands' in warnings[0]
    np.testing.assert_array_equal(node.command, [3.0, -2.0, 1.0])
    last = ros_double.published('/joint_states')[-1]
    np.testing.assert_array_equal(joint_state_arrays(last, JOINTS).effort, [3.0, -2.0, 1.0])
    assert reason in ''.join(warnings) or reason == 'non_finite'


def test_an_all_nan_command_means_no_command_yet(start_ros: Any) -> None:
    # ros2_control's forward command controllers treat an all-NaN message as "no command".
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0')
    node = PlantNode()
    ros_double.inject('/effort_controller/commands', _bad_command([float('nan')] * 3))
    ros_double.spin_until(lambda: node.plant.t >= 0.0035)
    assert node.command is None
    assert ros_double.warnings('plant') == []


def test_blow_up_stops_the_node_with_the_reason(capsys: pytest.CaptureFixture[str]) -> None:
    from node_helpers import ros_args

    from flexbeam_sim.plant_node import main

    # An energy bound far below the integrator's error: the blow-up monitor trips at once,
    # as it would on a real blow-up, and the node stops instead of publishing.
    ros_double.graph().spin_duration = 0.3
    status = main(ros_args('beam.modes:=2', 'sim.start_timeout:=0.0',
                           'sim.blowup_energy_rtol:=1e-15', 'sim.blowup_energy_atol:=1e-15',
                           'sim.initial_velocities:=[1.0, -1.0, 1.0]'))
    err = capsys.readouterr().err
    assert status == 1
    assert err.startswith('error: plant blew up at t = ')
    assert err.count('\n') == 1
    # Stopped at the step that tripped: nothing published after it.
    stopped_at = float(err.split('t = ')[1].split(' s')[0])
    assert len(ros_double.published('/joint_states')) == round(stopped_at * 1000)
    assert not ros_double.graph().initialized


def test_with_measurement_faults_the_truth_joint_states_are_published(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0',
              'faults.position_noise_std:=[0.001, 0.001, 0.001]')
    node = PlantNode()
    ros_double.spin_until(lambda: node.plant.t >= 0.0045)
    measured = [joint_state_arrays(m, JOINTS) for m in ros_double.published('/joint_states')]
    true = [joint_state_arrays(m, JOINTS)
            for m in ros_double.published('/flexbeam/truth/joint_states')]
    assert len(measured) == len(true) >= 5
    np.testing.assert_array_equal(true[0].position, [2.2, 1.7, 0.2])
    assert not np.array_equal(measured[0].position, true[0].position)  # noise on θ
    assert np.max(np.abs(measured[0].position - true[0].position)) < 0.01  # σ = 1 mrad


def test_without_faults_there_is_no_truth_joint_states_topic(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0')
    node = PlantNode()
    ros_double.spin_until(lambda: node.plant.t >= 0.0015)
    assert ros_double.published('/flexbeam/truth/joint_states') == []


def test_paced_plant_waits_for_late_commands_instead_of_stepping_on_old_ones(
        start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.0', 'sim.real_time_factor:=1.0',
              'sim.command_lag:=3')
    node = PlantNode()
    ros_double.run_for(0.02)  # open loop: no controller yet, real time
    sent = len(ros_double.published('/joint_states'))
    assert sent >= 15
    ros_double.inject('/effort_controller/commands', effort_command_msg([1.0, 2.0, 3.0]))
    ros_double.run_for(0.1)  # the loop is closed, and then no answer comes for 100 ms
    # At most command_lag states wait for their answer: 3 more, then it waits (counted).
    assert len(ros_double.published('/joint_states')) == sent + 3
    assert node.pacer.waits == 1
    for _ in range(3):
        ros_double.inject('/effort_controller/commands', effort_command_msg([1.0, 2.0, 3.0]))
    ros_double.spin_until_idle()
    assert len(ros_double.published('/joint_states')) == sent + 6
    ros_double.run_for(1.0)
    assert any('behind real time' in r.message for r in ros_double.graph().logs)


def test_the_first_state_waits_for_a_controller_and_an_observer(start_ros: Any) -> None:
    from flexbeam_controller.controller_node import ControllerNode
    from flexbeam_observer.observer_node import ObserverNode

    start_ros('beam.modes:=2', 'sim.start_timeout:=5.0')
    PlantNode()
    ros_double.run_for(0.5)
    assert ros_double.published('/joint_states') == []  # nobody would get it
    ObserverNode()
    ros_double.run_for(0.5)
    assert ros_double.published('/joint_states') == []
    ControllerNode()
    ros_double.run_for(0.01)
    states = ros_double.published('/joint_states')
    assert states
    assert joint_state_arrays(states[0], JOINTS).t == 0.0


def test_alone_the_plant_starts_after_the_start_timeout(start_ros: Any) -> None:
    start_ros('beam.modes:=2', 'sim.start_timeout:=0.5')
    PlantNode()
    ros_double.run_for(0.49)
    assert ros_double.published('/joint_states') == []
    ros_double.run_for(0.02)
    assert ros_double.published('/joint_states')
    assert any('no controller and no observer' in r.message for r in ros_double.graph().logs)

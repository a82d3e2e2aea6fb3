"""The nodes in lockstep give the embedded runner's closed loop (`flexbeam sil`): three or two."""

from typing import Any

import numpy as np
import ros_double

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_controller.controller_node import ControllerNode
from flexbeam_controller.observer_controller_node import ObserverControllerNode
from flexbeam_msgs_py.conversions import effort_command_array
from flexbeam_observer.observer_node import ObserverNode
from flexbeam_sim.plant_node import PlantNode

STEPS = 40


def _run_and_compare_with_the_runner(plant: PlantNode) -> None:
    """Spin STEPS periods; assert the plant and its last command equal `ClosedLoop`'s."""
    ros_double.spin_until(lambda: plant.plant.t >= STEPS * 1e-3 - 1e-12)
    reference = ClosedLoop(plant.base.params)
    reference.run(STEPS * 1e-3)
    assert reference.plant.t == plant.plant.t
    np.testing.assert_array_equal(plant.plant.state, reference.plant.state)
    commands = ros_double.published('/effort_controller/commands')
    # The plant steps [t_k, t_k+1] right after publishing the state at t_k, with the command
    # of t_k-1: at t = 40 ms the answer to the state at 39 ms is still on its way.
    assert len(commands) == STEPS - 1
    np.testing.assert_array_equal(effort_command_array(commands[-1], 3), plant.plant.tau)


def test_nodes_in_lockstep_reproduce_the_embedded_runner(start_ros: Any) -> None:
    # Same parameters, same timing (one period of delay), the estimate passed as float64 in
    # the control link: the same loop bit for bit.
    start_ros('beam.modes:=3', 'sim.real_time_factor:=0.0')
    plant, observer, controller = PlantNode(), ObserverNode(), ControllerNode()
    _run_and_compare_with_the_runner(plant)
    assert plant.pacer.timeouts == 0
    assert ros_double.warnings() == []
    assert observer.guard.dropped == controller.guard.dropped == 0


def test_plant_and_combined_observer_controller_in_lockstep_reproduce_it(start_ros: Any) -> None:
    # One node instead of two: the same commands bit for bit, one /joint_states reader.
    start_ros('beam.modes:=3', 'sim.real_time_factor:=0.0')
    ros_double.listen('/flexbeam/estimate/joint_states')  # a viewer of θ̂
    plant, combined = PlantNode(), ObserverControllerNode()
    _run_and_compare_with_the_runner(plant)
    # The loop closed on the first state, not after sim.start_timeout: the start gate counts
    # one reader of /joint_states for the one node that writes commands and estimates.
    assert plant.pacer.timeouts == 0
    assert not any('start_timeout' in r.message for r in ros_double.graph().logs)
    assert ros_double.warnings() == []
    answered = STEPS - 1  # the state at 39 ms is on its way, as above
    assert combined.observer.estimates == answered
    # Each output only while it has a reader: θ̂ for the viewer; not the control link, not
    # /clock, not the field topics.
    assert len(ros_double.published('/flexbeam/estimate/joint_states')) == answered
    for topic in ('/flexbeam/estimate/control', '/clock', '/flexbeam/estimate/beam',
                  '/flexbeam/truth/beam', '/flexbeam/beam_markers'):
        assert ros_double.published(topic) == [], topic
    assert combined.summary() == (f'{answered} samples received, {answered} answered with an '
                                  f'estimate, 0 dropped; {answered} answered by eq. 51, 0 by '
                                  'G(θ) only (watchdog)')

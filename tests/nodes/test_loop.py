"""The three nodes in lockstep give the embedded runner's closed loop (`flexbeam sil`)."""

from typing import Any

import numpy as np
import ros_double

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_controller.controller_node import ControllerNode
from flexbeam_msgs_py.conversions import effort_command_array
from flexbeam_observer.observer_node import ObserverNode
from flexbeam_sim.plant_node import PlantNode

STEPS = 40


def test_nodes_in_lockstep_reproduce_the_embedded_runner(start_ros: Any) -> None:
    # Same parameters, same timing (one period of delay), the estimate passed as float64 in
    # the control link: the same loop bit for bit.
    start_ros('beam.modes:=3', 'sim.real_time_factor:=0.0')
    plant, observer, controller = PlantNode(), ObserverNode(), ControllerNode()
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
    assert plant.pacer.timeouts == 0
    assert ros_double.warnings() == []
    assert observer.guard.dropped == controller.guard.dropped == 0

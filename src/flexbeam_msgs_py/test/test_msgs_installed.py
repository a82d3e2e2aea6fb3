"""colcon test of flexbeam_msgs_py: the installed package's parameter schema and conversions."""

import numpy as np

from flexbeam_msgs_py.conversions import joint_state_arrays, joint_state_msg
from flexbeam_msgs_py.params.schema import load_parameters


def test_defaults_are_the_papers_tables():
    params = load_parameters(None, [])
    # Table 1: EI = 20 N m², ρK = 0.5 kg/m, l = 1 m; scenario θd = (2.3, 1.8, 0.1) rad.
    assert params['beam.flexural_rigidity'] == 20.0
    assert params['beam.linear_density'] == 0.5
    np.testing.assert_array_equal(params['controller.target_positions'], [2.3, 1.8, 0.1])


def test_joint_state_picks_joints_by_name():
    msg = joint_state_msg(1.5, ['joint3', 'gripper', 'joint1', 'joint2'],
                          [0.3, 9.0, 0.1, 0.2], [3.0, 9.0, 1.0, 2.0])
    sample = joint_state_arrays(msg, ['joint1', 'joint2', 'joint3'])
    np.testing.assert_array_equal(sample.position, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(sample.velocity, [1.0, 2.0, 3.0])
    assert sample.effort is None

"""Observer and controller against real joint drivers, on wall time.

    ros2 launch flexbeam_observer hardware.launch.py [params_file:=FILE] [split:=true]
                                                     [record:=true] [bag:=DIR]

The observer and the controller run in one node (flexbeam_controller's observer_controller);
split:=true runs them as two (observer, controller).

The robot side provides /joint_states (joint1..3: position, velocity, effort) and takes
/effort_controller/commands (std_msgs/Float64MultiArray, joint order): ros2_control's
joint_state_broadcaster and a JointGroupEffortController named effort_controller (docs/ros2.md).
Its bringup also runs robot_state_publisher with the robot's URDF. No plant, no /clock.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from flexbeam_msgs_py.markers import BEAM_MARKERS
from flexbeam_msgs_py.topics import CLOCK_TOPIC, TOPICS, TRUTH_BEAM, TRUTH_TIP, absolute

# Topics only the simulator publishes; a real robot has no beam truth (a wrist force/torque
# sensor can publish /flexbeam/truth/root_wrench, so that one is recorded).
_SIM_ONLY = {CLOCK_TOPIC.name, TRUTH_BEAM.name, TRUTH_TIP.name}


def _recorder(context, *args, **kwargs):
    topics = [absolute(t.name) for t in TOPICS if t.name not in _SIM_ONLY]
    cmd = ['ros2', 'bag', 'record', '-s', 'mcap']
    bag = LaunchConfiguration('bag').perform(context)
    if bag:
        cmd += ['-o', bag]
    return [ExecuteProcess(cmd=cmd + topics + [absolute(BEAM_MARKERS.name)], output='screen',
                           condition=IfCondition(LaunchConfiguration('record')))]


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('flexbeam_msgs_py'), 'config', 'paper.yaml']),
            description='ROS 2 params file of the observer and the controller'),
        DeclareLaunchArgument('record', default_value='false',
                              description='true: ros2 bag record -s mcap of the contract topics'),
        DeclareLaunchArgument('bag', default_value='',
                              description='bag directory for record:=true (default: rosbag2)'),
        DeclareLaunchArgument('split', default_value='false',
                              description='true: the observer and the controller as two nodes '
                                          '(default: one observer_controller node)'),
        *(Node(package=package, executable=executable, name=executable, output='screen',
               parameters=[params_file, {'use_sim_time': False}], condition=condition)
          for package, executable, condition in (
              ('flexbeam_controller', 'observer_controller',
               UnlessCondition(LaunchConfiguration('split'))),
              ('flexbeam_observer', 'observer', IfCondition(LaunchConfiguration('split'))),
              ('flexbeam_controller', 'controller', IfCondition(LaunchConfiguration('split'))))),
        OpaqueFunction(function=_recorder),
    ])

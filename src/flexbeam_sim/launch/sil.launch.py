"""Software in the loop: the plant and the observer_controller node on simulation time.

    ros2 launch flexbeam_sim sil.launch.py [params_file:=FILE] [split:=true] [record:=true]
                                           [bag:=DIR]

By default the observer and the controller run in one node (flexbeam_controller's
observer_controller: one callback per period less in the loop's serial chain, which a 1 kHz
loop in real time needs on a small machine, docs/ros2.md); split:=true runs them as the two
nodes observer and controller, with the /flexbeam/estimate/control link between them.
The plant publishes /clock and paces itself from steady time (sim.real_time_factor; 0 =
lockstep with the controller). The three flexbeam nodes take time from the message stamps and
the steady clock, so they do not subscribe to /clock (a callback per period each, on a 1 kHz
clock); robot_state_publisher and the recorder run on /clock time (use_sim_time).
record:=true starts `ros2 bag record -s mcap` of the contract topics, the observer's
/flexbeam/estimate/control (so that `flexbeam eval` starts its offline observer from the online
estimate when the recorder missed the first samples) and the beam markers, with the observer's
parameters in the bag's custom_data as `flexbeam sil` stores them (the bag directory is `bag`,
or rosbag2's rosbag2_<date> default).
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, LogInfo, OpaqueFunction
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from flexbeam_msgs_py.errors import FlexbeamError
from flexbeam_msgs_py.markers import BEAM_MARKERS
from flexbeam_msgs_py.params.schema import build_parameters, read_params_file
from flexbeam_msgs_py.topics import ESTIMATE_CONTROL, TOPICS, absolute

#: custom_data key of the run's parameters (`flexbeam_bringup.recording.PARAMETERS_KEY`).
PARAMETERS_KEY = 'flexbeam.parameters'


def _robot_state_publisher(context, *args, **kwargs):
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        get_package_prefix('robot_state_publisher')
    except PackageNotFoundError:
        # A minimal ROS 2 install: the loop needs no TF, RViz does.
        return [LogInfo(msg='robot_state_publisher is not installed: no /robot_description '
                            'and no TF of the arm; the loop runs without them')]
    urdf = Path(PathJoinSubstitution(
        [FindPackageShare('flexbeam_sim'), 'urdf', 'flexbeam.urdf']).perform(context))
    return [Node(
        package='robot_state_publisher', executable='robot_state_publisher',
        name='robot_state_publisher', output='screen',
        parameters=[{'robot_description': urdf.read_text(encoding='utf-8'),
                     'use_sim_time': True}],
    )]


def _recorder(context, *args, **kwargs):
    topics = [absolute(topic.name) for topic in (*TOPICS, ESTIMATE_CONTROL, BEAM_MARKERS)]
    cmd = ['ros2', 'bag', 'record', '-s', 'mcap', '--use-sim-time']
    bag = LaunchConfiguration('bag').perform(context)
    if bag:
        cmd += ['-o', bag]
    try:
        params = build_parameters(read_params_file(
            LaunchConfiguration('params_file').perform(context), node_name='observer'))
    except FlexbeamError:
        params = None  # the nodes refuse the file and say why; the bag then stores none
    if params is not None:
        # rosbag2 splits KEY=VALUE at every '=': the canonical YAML has none.
        cmd += ['--custom-data', f'{PARAMETERS_KEY}={params.to_ros_yaml()}']
    return [ExecuteProcess(cmd=[*cmd, '--topics', *topics], output='screen',
                           condition=IfCondition(LaunchConfiguration('record')))]


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    split = LaunchConfiguration('split')
    flexbeam_nodes = [
        Node(package=package, executable=executable, name=executable, output='screen',
             parameters=[params_file, {'use_sim_time': False}], condition=condition)
        for package, executable, condition in (
            ('flexbeam_sim', 'plant', None),
            ('flexbeam_controller', 'observer_controller', UnlessCondition(split)),
            ('flexbeam_observer', 'observer', IfCondition(split)),
            ('flexbeam_controller', 'controller', IfCondition(split)))
    ]
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('flexbeam_msgs_py'), 'config', 'paper.yaml']),
            description='ROS 2 params file of every node (the same file flexbeam sil reads)'),
        DeclareLaunchArgument('split', default_value='false',
                              description='true: the observer and the controller as two nodes '
                                          '(default: one observer_controller node)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='true: ros2 bag record -s mcap of the contract topics'),
        DeclareLaunchArgument('bag', default_value='',
                              description='bag directory for record:=true (default: rosbag2)'),
        *flexbeam_nodes,
        OpaqueFunction(function=_robot_state_publisher),
        OpaqueFunction(function=_recorder),
    ])

"""A stand-in joint driver: ``/joint_states`` at 500 Hz as a real bring-up's broadcaster sends it.

Joint order joint3, gripper, joint1, joint2; position and effort, no velocity; stamped with
wall time; the arm at rest at the paper's initial pose with its gravity torque as effort. Run
as a script under a sourced ROS 2 (``python standin_driver.py``); stops on SIGINT or SIGTERM.
"""

import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

#: θ (2.2, 1.7, 0.2) rad and G(θ) [N m] of the paper model, in the driver's order.
NAMES = ['joint3', 'gripper', 'joint1', 'joint2']
POSITION = [0.2, 0.0, 2.2, 1.7]
EFFORT = [-3.8, 0.0, -105.5, -40.9]
PERIOD = 0.002


def main() -> None:
    """Publish until shut down."""
    rclpy.init()
    node = Node('standin_driver')
    publisher = node.create_publisher(JointState, 'joint_states', 10)
    msg = JointState(name=NAMES, position=POSITION, effort=EFFORT)
    msg.header.frame_id = 'base_link'
    next_at = time.monotonic()
    try:
        while rclpy.ok():
            msg.header.stamp = node.get_clock().now().to_msg()
            publisher.publish(msg)
            next_at += PERIOD
            time.sleep(max(0.0, next_at - time.monotonic()))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

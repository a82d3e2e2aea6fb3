"""The floor of a three-node loop on this machine: a bare ring of rclpy processes over DDS.

Three processes, as the plant, observer and controller: process i takes a JointState on
``/ring/m<i>`` and publishes it on ``/ring/m<i+1 mod 3>`` (reliable, keep last 10; typed
messages, or ``--raw`` bytes republished as they came). Process 0 counts round trips per
wall second: the lockstep periods per second that rclpy and DDS alone allow, to read the node
loop's figure of ``benchmarks/ros_loop.py`` against. Needs a sourced ROS 2 (``ROS_DOMAIN_ID``
of your own). Usage::

    python benchmarks/ros_ring.py [--seconds 10] [--raw]
"""

import argparse
import subprocess
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

SIZE = 3


def member(index: int, raw: bool, seconds: float) -> None:
    """Process ``index`` of the ring; process 0 starts it and prints the rate."""
    rclpy.init()
    node = Node(f'ring_{index}')
    out = node.create_publisher(JointState, f'/ring/m{(index + 1) % SIZE}', 10)
    laps = [0]

    def forward(msg: object) -> None:
        out.publish(msg)  # with raw=True: the serialised bytes as they came
        laps[0] += 1

    node.create_subscription(JointState, f'/ring/m{index}', forward, 10, raw=raw)
    try:
        if index:
            rclpy.spin(node)
            return
        while node.count_subscribers(f'/ring/m{1 % SIZE}') < 1 or node.count_publishers(
                f'/ring/m{index}') < 1:
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(1.0)  # the other members' matching
        out.publish(JointState(name=['joint1', 'joint2', 'joint3'], position=[2.2, 1.7, 0.2],
                               velocity=[0.0] * 3, effort=[0.0] * 3))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        laps[0] = 0
        start = time.monotonic()
        while time.monotonic() < start + seconds:
            rclpy.spin_once(node, timeout_sec=0.1)
        print(f'{"raw" if raw else "typed"} ring of {SIZE}: '
              f'{laps[0] / (time.monotonic() - start):.0f} round trips per wall second')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> None:
    """Start the ring's members 1.. as processes, run member 0 here."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--raw', action='store_true', help='raw=True subscriptions')
    parser.add_argument('--member', type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.member:
        member(args.member, args.raw, args.seconds)
        return
    extra = ['--raw'] if args.raw else []
    others = [subprocess.Popen([sys.executable, __file__, '--member', str(i), *extra])
              for i in range(1, SIZE)]
    try:
        member(0, args.raw, args.seconds)
    finally:
        for process in others:
            process.terminate()
            process.wait()


if __name__ == '__main__':
    main()

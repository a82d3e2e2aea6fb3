"""CPU per subscription callback on a real rclpy: typed messages vs raw CDR and the project codec.

A publisher process sends ``/bench/joint_states`` at ``--rate`` (JointStates of the plant's
shape: 3 joints, stamped, position/velocity/effort; reliable, keep last 10; the rate below what
the subscriber takes, so that every message is taken and the receive thread's work is per
callback) while this process takes them on a SingleThreadedExecutor for ``--seconds`` and
counts its own CPU time per callback, in four ways:

* ``typed``: rclpy deserialises into a message object, the callback does nothing;
* ``typed+read``: and the callback reads it as the nodes do (`joint_state_arrays`);
* ``raw``: ``raw=True``, the callback gets the CDR bytes and does nothing;
* ``raw+read``: and reads them with rosbags' typestore and `joint_state_arrays` (the project's
  own CDR codec, measured 1.13x faster than ``typed+read`` here in issue 15, was removed).

The user-visible figure is ``typed+read`` vs ``raw+read``: what a node would save per sample.
Needs a sourced ROS 2 (``ROS_DOMAIN_ID`` of your own). Usage::

    python benchmarks/ros_callbacks.py [--seconds 5] [--rounds 3] [--rate 1000]
"""

import argparse
import subprocess
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from flexbeam_msgs_py.conversions import joint_state_arrays
from flexbeam_msgs_py.messages import deserialize

TOPIC = '/bench/joint_states'
JOINTS = ('joint1', 'joint2', 'joint3')


def publish_forever(rate: float) -> None:
    """Publish JointStates at ``rate`` [Hz] until terminated."""
    rclpy.init()
    node = Node('bench_publisher')
    pub = node.create_publisher(JointState, TOPIC, 10)
    msg = JointState(name=list(JOINTS), position=[2.2, 1.7, 0.2], velocity=[0.0, 0.1, 0.2],
                     effort=[-100.0, -40.0, -4.0])
    next_at = time.monotonic()
    try:
        while rclpy.ok():
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            next_at += 1.0 / rate
            time.sleep(max(0.0, next_at - time.monotonic()))
    except KeyboardInterrupt:
        pass


def measure(mode: str, seconds: float) -> float:
    """Callbacks per CPU second of this process in ``mode`` (and the fraction of wall time)."""
    node = Node(f'bench_{mode.replace("+", "_")}')
    count = 0

    def callback(msg: object) -> None:
        nonlocal count
        count += 1
        if mode == 'typed+read':
            joint_state_arrays(msg, JOINTS)
        elif mode == 'raw+read':
            data: bytes = msg  # type: ignore[assignment]
            joint_state_arrays(deserialize(data, 'sensor_msgs/msg/JointState'), JOINTS)

    node.create_subscription(JointState, TOPIC, callback, 10, raw=mode.startswith('raw'))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # matching and warm-up
        executor.spin_once(timeout_sec=0.1)
    count = 0
    cpu0, wall_end = time.process_time(), time.monotonic() + seconds
    while time.monotonic() < wall_end:
        executor.spin_once(timeout_sec=0.1)
    cpu = time.process_time() - cpu0
    executor.remove_node(node)
    node.destroy_node()
    return count / cpu


def main() -> None:
    """Start the flood, measure the four modes, print them."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='per mode and round')
    parser.add_argument('--rounds', type=int, default=3, help='interleaved rounds (median)')
    parser.add_argument('--rate', type=float, default=1000.0, help='messages per second')
    parser.add_argument('--publish', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish_forever(args.rate)
        return
    flood = subprocess.Popen([sys.executable, __file__, '--publish', '--rate', str(args.rate)])
    rclpy.init()
    try:
        modes = ('typed', 'typed+read', 'raw', 'raw+read')
        # Interleaved rounds and the median: a shared machine's load drifts over a run.
        runs = [[measure(mode, args.seconds) for mode in modes] for _ in range(args.rounds)]
        rates = {mode: float(np.median([run[k] for run in runs]))
                 for k, mode in enumerate(modes)}
    finally:
        flood.terminate()
        flood.wait()
        rclpy.try_shutdown()
    for mode, rate in rates.items():
        print(f'{mode:11s} {rate:8.0f} callbacks per CPU s  ({1e6 / rate:6.1f} µs each)')
    print(f'raw+read vs typed+read: {rates["raw+read"] / rates["typed+read"]:.2f}x')


if __name__ == '__main__':
    main()

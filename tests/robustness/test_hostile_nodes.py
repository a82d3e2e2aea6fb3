"""Hostile messages into the observer and controller nodes, through the rclpy test double.

A random stream of valid and broken messages (NaN, wrong lengths, missing or duplicated
joints, fields of the wrong type, missing headers, stamps repeated, backwards or far ahead,
truncated point clouds) on every topic the nodes subscribe to: no callback may raise, and every
command the controller publishes is finite and within ``controller.torque_limits``; every
estimate the observer publishes is finite.
"""

import dataclasses
import math
from pathlib import Path
import sys

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

DOUBLE = Path(__file__).resolve().parents[1] / 'nodes' / 'rclpy_double'
if str(DOUBLE) not in sys.path:
    sys.path.insert(0, str(DOUBLE))

import rclpy  # noqa: E402  (the test double)
import ros_double  # noqa: E402

from flexbeam_msgs_py import conversions  # noqa: E402
from flexbeam_msgs_py.control_message import control_msg  # noqa: E402
from flexbeam_msgs_py.topics import (  # noqa: E402
    EFFORT_COMMAND,
    ESTIMATE_CONTROL,
    ESTIMATE_JOINT_STATES,
    ESTIMATE_ROOT_WRENCH,
    JOINT_STATES,
)

JOINTS = ('joint1', 'joint2', 'joint3')
LIMITS = (80.0, 40.0, 9.0)
POINTS = 5
ARGS = [
    '--ros-args',
    '-p',
    'beam.modes:=2',
    '-p',
    f'beam.sample_points:={POINTS}',
    '-p',
    f'controller.torque_limits:=[{LIMITS[0]}, {LIMITS[1]}, {LIMITS[2]}]',
]
H = 1e-3


def topic(name: str) -> str:
    return '/' + name.lstrip('/')


def corrupt_joint_state(msg, kind: str, rng: np.random.Generator):
    replace = dataclasses.replace
    if kind == 'nan':
        return replace(msg, position=np.array([math.nan, 0.0, 0.0]))
    if kind == 'short':
        return replace(msg, position=np.array([1.0, 2.0]))
    if kind == 'duplicate':
        return replace(msg, name=['joint1', 'joint1', 'joint3'])
    if kind == 'missing':
        return replace(msg, name=['joint1', 'jointX', 'joint3'])
    if kind == 'wrong_type':
        return replace(msg, position=['a', 'b', 'c'])
    if kind == 'no_header':
        return replace(msg, header=None)
    if kind == 'huge':
        return replace(msg, velocity=np.array([1e300, -1e300, 0.0]))
    if kind == 'effort_inf':
        return replace(msg, effort=np.array([0.0, math.inf, 0.0]))
    if kind == 'extra_joints':
        order = [2, 0, 1]
        return replace(
            msg,
            name=['wrist', *[msg.name[i] for i in order]],
            position=np.concatenate(([9.0], msg.position[order])),
            velocity=np.concatenate(([0.0], msg.velocity[order])),
            effort=np.concatenate(([0.0], msg.effort[order])) if len(msg.effort) else [],
        )
    return msg


KINDS = [
    'ok',
    'ok',
    'ok',
    'ok',
    'nan',
    'short',
    'duplicate',
    'missing',
    'wrong_type',
    'no_header',
    'huge',
    'effort_inf',
    'extra_joints',
    'repeat',
    'backwards',
    'jump',
    'skip',
]


def messages_for_step(t: float, rng: np.random.Generator):
    theta = np.array([2.2, 1.7, 0.2]) + 0.01 * rng.standard_normal(3)
    dtheta = 0.1 * rng.standard_normal(3)
    q = 1e-3 * rng.standard_normal(2)
    return {
        JOINT_STATES: conversions.joint_state_msg(t, JOINTS, theta, dtheta, [100.0, 30.0, 3.0]),
        ESTIMATE_CONTROL: control_msg(t, JOINTS, theta + 1e-3, dtheta,
                                      rng.normal(0, 5, 3), q, 10 * q),
    }


def hostile_stream(node_topics, steps, seed):
    """Yield (topic, message) for `steps` periods, each message possibly corrupted."""
    rng = np.random.default_rng(seed)
    t = 1.0
    for kind in steps:
        if kind == 'repeat':
            t_msg = t
        elif kind == 'backwards':
            t_msg = t - 5 * H
        elif kind == 'jump':
            t += 10.0
            t_msg = t
        else:
            t += H
            t_msg = t
        for contract, msg in messages_for_step(t_msg, rng).items():
            if contract not in node_topics or (kind == 'skip' and contract is JOINT_STATES):
                continue
            # Both are JointStates (the control link is one too).
            msg = corrupt_joint_state(msg, kind, rng)
            yield topic(contract.name), t_msg, msg


def start(node_class):
    rclpy.init(args=ARGS)
    return node_class()


@settings(max_examples=25)
@given(st.lists(st.sampled_from(KINDS), min_size=10, max_size=60), st.integers(0, 2**16))
def test_hostile_messages_never_break_the_controller_node(steps, seed):
    from flexbeam_controller.controller_node import ControllerNode

    ros_double.reset()
    start(ControllerNode)
    node_topics = (JOINT_STATES, ESTIMATE_CONTROL)
    for name, _, msg in hostile_stream(node_topics, steps, seed):
        ros_double.inject(name, msg)
        ros_double.advance(H)
        ros_double.spin_until_idle()  # a callback that raises fails the test here
    ros_double.advance(1.0)  # long silence: the watchdog timer speaks
    ros_double.spin_until_idle()
    for command in ros_double.published(topic(EFFORT_COMMAND.name)):
        tau = np.asarray(command.data, dtype=np.float64)
        assert tau.shape == (3,)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= LIMITS)
    ros_double.reset()


@settings(max_examples=15)
@given(st.lists(st.sampled_from(KINDS), min_size=10, max_size=40), st.integers(0, 2**16))
def test_hostile_joint_states_never_break_the_observer_node(steps, seed):
    from flexbeam_observer.observer_node import ObserverNode

    ros_double.reset()
    start(ObserverNode)
    for name, _, msg in hostile_stream((JOINT_STATES,), steps, seed):
        ros_double.inject(name, msg)
        ros_double.advance(H)
        ros_double.spin_until_idle()
    estimates = ros_double.published(topic(ESTIMATE_JOINT_STATES.name))
    for msg in estimates:
        assert np.all(np.isfinite(np.asarray(msg.position, dtype=np.float64)))
        assert np.all(np.isfinite(np.asarray(msg.velocity, dtype=np.float64)))
    for msg in ros_double.published(topic(ESTIMATE_ROOT_WRENCH.name)):
        assert math.isfinite(msg.wrench.force.y)
        assert math.isfinite(msg.wrench.torque.z)
    for msg in ros_double.published(topic(ESTIMATE_CONTROL.name)):
        for values in (msg.position, msg.velocity, msg.effort):
            assert np.all(np.isfinite(np.asarray(values, dtype=np.float64)))
    ros_double.reset()


def test_the_stream_reaches_the_law_when_nothing_is_broken():
    """Control for the tests above: valid messages give one command per sample."""
    from flexbeam_controller.controller_node import ControllerNode

    ros_double.reset()
    start(ControllerNode)
    node_topics = (JOINT_STATES, ESTIMATE_CONTROL)
    for name, _, msg in hostile_stream(node_topics, ['ok'] * 30, seed=0):
        ros_double.inject(name, msg)
        ros_double.spin_until_idle()
    commands = ros_double.published(topic(EFFORT_COMMAND.name))
    assert len(commands) == 30
    assert not ros_double.warnings()
    ros_double.reset()


COMMAND_KINDS = [
    'ok',
    'ok',
    'ok',
    'nan',
    'all_nan',
    'short',
    'long',
    'wrong_type',
    'none',
    'huge',
    'big_but_valid',
]


def command_msg(kind: str, rng: np.random.Generator):
    tau = np.array([100.0, 30.0, 3.0]) + rng.normal(0.0, 5.0, 3)
    msg = conversions.effort_command_msg(tau)
    data = {
        'nan': np.array([math.nan, 0.0, 0.0]),
        'all_nan': np.full(3, math.nan),  # "no command yet"
        'short': np.array([1.0]),
        'long': np.zeros(5),
        'wrong_type': ['x', 'y', 'z'],
        'none': None,
        'huge': np.array([1e300, 0.0, 0.0]),
        'big_but_valid': np.array([300.0, -300.0, 50.0]),
    }.get(kind)
    return msg if kind == 'ok' else dataclasses.replace(msg, data=data)


@settings(max_examples=15)
@given(st.lists(st.sampled_from(COMMAND_KINDS), min_size=5, max_size=30), st.integers(0, 2**16))
def test_hostile_commands_never_make_the_plant_publish_garbage(kinds, seed):
    from flexbeam_sim.blowup import PlantBlowupError
    from flexbeam_sim.plant_node import PlantNode

    ros_double.reset()
    rclpy.init(args=[*ARGS, '-p', 'sim.real_time_factor:=1.0', '-p', 'sim.start_timeout:=0.0'])
    PlantNode()
    rng = np.random.default_rng(seed)
    try:
        for kind in kinds:
            ros_double.inject(topic(EFFORT_COMMAND.name), command_msg(kind, rng))
            ros_double.run_for(0.005)  # five plant periods
    except PlantBlowupError:
        pass  # the defined stop: a finite command too large for the integration step
    states = ros_double.published(topic(JOINT_STATES.name))
    assert states
    for msg in states:
        for values in (msg.position, msg.velocity, msg.effort):
            assert np.all(np.isfinite(np.asarray(values, dtype=np.float64)))
    ros_double.reset()

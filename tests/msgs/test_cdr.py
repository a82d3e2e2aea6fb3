"""The direct CDR packers write exactly the bytes of rosbags' generic serialiser."""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.cdr import clock_cdr, float64_multi_array_cdr, joint_state_cdr, pack_message
from flexbeam_msgs_py.messages import message_class, typestore

rosbags = pytest.importorskip('rosbags')

JOINT_STATE = 'sensor_msgs/msg/JointState'
MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
CLOCK = 'rosgraph_msgs/msg/Clock'

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
vectors = st.lists(floats, max_size=7)
texts = st.text(max_size=12)


def reference(msg, type_name: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, type_name))


def rosbags_joint_state(sec, nanosec, frame, names, position, velocity, effort):
    store = typestore().types
    header = store['std_msgs/msg/Header'](
        stamp=store['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame)
    return store[JOINT_STATE](header=header, name=list(names),
                              position=np.array(position, dtype=np.float64),
                              velocity=np.array(velocity, dtype=np.float64),
                              effort=np.array(effort, dtype=np.float64))


@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1), texts,
       st.lists(texts, max_size=5), vectors, vectors, vectors)
def test_joint_state_bytes_equal_rosbags(sec, nanosec, frame, names, position, velocity,
                                         effort):
    msg = rosbags_joint_state(sec, nanosec, frame, names, position, velocity, effort)
    packed = joint_state_cdr(sec, nanosec, frame, names, position, velocity, effort)
    assert packed == reference(msg, JOINT_STATE)
    assert pack_message(msg, JOINT_STATE) == packed


@given(vectors, st.lists(st.tuples(texts, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)),
                         max_size=3), st.integers(0, 2**32 - 1))
def test_float64_multi_array_bytes_equal_rosbags(data, dims, offset):
    store = typestore().types
    layout = store['std_msgs/msg/MultiArrayLayout'](
        dim=[store['std_msgs/msg/MultiArrayDimension'](label=lab, size=size, stride=stride)
             for lab, size, stride in dims], data_offset=offset)
    msg = store[MULTI_ARRAY](layout=layout, data=np.array(data, dtype=np.float64))
    packed = float64_multi_array_cdr(data, dims, offset)
    assert packed == reference(msg, MULTI_ARRAY)
    assert pack_message(msg, MULTI_ARRAY) == packed


@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
def test_clock_bytes_equal_rosbags(sec, nanosec):
    store = typestore().types
    msg = store[CLOCK](clock=store['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec))
    assert clock_cdr(sec, nanosec) == reference(msg, CLOCK)


def test_the_loop_messages_pack_like_rosbags():
    # What the embedded loop writes every period, built by the conversions.
    names = ('joint1', 'joint2', 'joint3')
    cases = [
        (conversions.joint_state_msg(1.234, names, [2.2, 1.7, 0.2], [0.1, -0.2, 0.3],
                                     [10.0, 5.0, 1.0]), JOINT_STATE),
        (conversions.joint_state_msg(0.5, names, [2.2, 1.7, 0.2]), JOINT_STATE),
        (conversions.effort_command_msg(np.array([1.0, -2.0, 3.0])), MULTI_ARRAY),
        (conversions.clock_msg(12.345), CLOCK),
    ]
    for msg, type_name in cases:
        if not hasattr(msg, '__msgtype__'):
            pytest.skip('rosidl classes: rclpy serialises')
        assert pack_message(msg, type_name) == reference(msg, type_name)


def test_other_types_are_left_to_the_generic_serialiser():
    assert message_class('geometry_msgs/msg/PointStamped') is not None
    assert pack_message(object(), 'geometry_msgs/msg/PointStamped') is None

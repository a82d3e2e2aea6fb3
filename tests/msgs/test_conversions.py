"""Arrays ↔ messages for every contract topic: exact roundtrips through CDR, clear errors."""

from typing import Any

from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest

from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import deserialize, serialize
from flexbeam_msgs_py.topics import BASE_FRAME, BEAM_FRAME, TOPICS

JOINTS = ('joint1', 'joint2', 'joint3')
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
times = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)
vec3 = hnp.arrays(np.float64, 3, elements=finite)


def through_cdr(msg: Any, type_name: str) -> Any:
    return deserialize(serialize(msg, type_name), type_name)


@given(ns=st.integers(min_value=-(2**62), max_value=2**62))
def test_stamp_roundtrips_nanoseconds_exactly(ns: int) -> None:
    stamp = cv.stamp_from_ns(ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert cv.stamp_to_ns(stamp) == ns


@given(t=times)
def test_stamp_from_seconds_is_within_half_a_nanosecond(t: float) -> None:
    back = cv.stamp_to_seconds(cv.stamp_from_seconds(t))
    assert abs(back - t) <= 0.5e-9 + 1e-15 * t


def test_simulation_steps_give_exact_stamps() -> None:
    # t_k = k / 1000 Hz lands on whole milliseconds, with no float drift in the stamp.
    for k in (0, 1, 999, 1000, 123_456_789):
        assert cv.stamp_to_ns(cv.stamp_from_seconds(k / 1000.0)) == k * 1_000_000


@given(t=times)
def test_clock_roundtrip(t: float) -> None:
    msg = through_cdr(cv.clock_msg(t), 'rosgraph_msgs/msg/Clock')
    assert cv.clock_seconds(msg) == cv.stamp_to_seconds(cv.stamp_from_seconds(t))


@given(t=times, position=vec3, velocity=vec3, effort=vec3)
def test_joint_state_roundtrip(t: float, position: np.ndarray, velocity: np.ndarray,
                               effort: np.ndarray) -> None:
    msg = cv.joint_state_msg(t, JOINTS, position, velocity, effort)
    sample = cv.joint_state_arrays(through_cdr(msg, 'sensor_msgs/msg/JointState'), JOINTS)
    np.testing.assert_array_equal(sample.position, position)
    assert sample.velocity is not None
    assert sample.effort is not None
    np.testing.assert_array_equal(sample.velocity, velocity)
    np.testing.assert_array_equal(sample.effort, effort)
    assert msg.header.frame_id == BASE_FRAME


@given(position=vec3, perm=st.permutations([0, 1, 2, 3]))
def test_joint_state_picks_joints_by_name_from_any_order(position: np.ndarray,
                                                         perm: list[int]) -> None:
    names = [(*JOINTS, 'gripper')[i] for i in perm]
    values = np.append(position, 7.0)[perm]
    msg = cv.joint_state_msg(0.0, names, values)
    sample = cv.joint_state_arrays(msg, JOINTS)
    np.testing.assert_array_equal(sample.position, position)
    assert sample.velocity is None
    assert sample.effort is None


def test_joint_state_with_nan_interface_reads_as_absent() -> None:
    # joint_state_broadcaster writes NaN where a joint has no such interface.
    msg = cv.joint_state_msg(0.0, JOINTS, [1.0, 2.0, 3.0])
    msg.velocity = np.full(3, np.nan)
    assert cv.joint_state_arrays(msg, JOINTS).velocity is None


@pytest.mark.parametrize(('edit', 'match'), [
    (lambda m: setattr(m, 'name', ['joint1', 'joint2', 'joint2']), 'not distinct'),
    (lambda m: setattr(m, 'name', ['joint1', 'joint2', 'elbow']),
     r"lacks joints \['joint3'\]: expected \['joint1', 'joint2', 'joint3'\]"),
    (lambda m: setattr(m, 'position', np.array([1.0, 2.0])), '3 names but 2 positions'),
    (lambda m: setattr(m, 'velocity', np.array([1.0])), '3 names but 1 velocity'),
    (lambda m: setattr(m, 'position', np.array([1.0, np.nan, 3.0])), 'position .* not finite'),
    (lambda m: setattr(m, 'effort', np.array([1.0, np.nan, 3.0])), 'effort .* not finite'),
    (lambda m: setattr(m, 'velocity', np.array([np.inf, 0.0, 0.0])), 'velocity .* not finite'),
])
def test_bad_joint_state_raises_message_error(edit: Any, match: str) -> None:
    msg = cv.joint_state_msg(0.0, JOINTS, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    edit(msg)
    with np.errstate(invalid='ignore'), pytest.raises(MessageError, match=match):
        cv.joint_state_arrays(msg, JOINTS)


def test_joint_state_builder_rejects_bad_arrays() -> None:
    build = cv.joint_state_msg
    with pytest.raises(MessageError, match='position needs 3 values, got 2'):
        build(0.0, JOINTS, [1.0, 2.0])
    with pytest.raises(MessageError, match='velocity is not finite'):
        build(0.0, JOINTS, [1.0, 2.0, 3.0], [np.nan, 0.0, 0.0])
    with pytest.raises(MessageError, match='effort needs 3 values, got 2'):
        build(0.0, JOINTS, [1.0, 2.0, 3.0], None, [1.0, 2.0])


@given(tau=vec3)
def test_effort_command_roundtrip(tau: np.ndarray) -> None:
    msg = through_cdr(cv.effort_command_msg(tau), 'std_msgs/msg/Float64MultiArray')
    out = cv.effort_command_array(msg, 3)
    assert out is not None
    np.testing.assert_array_equal(out, tau)
    assert list(msg.layout.dim) == []


def test_effort_command_errors_and_no_command() -> None:
    with pytest.raises(MessageError, match='needs 3 values, got 2'):
        cv.effort_command_array(cv.effort_command_msg([1.0, 2.0]), 3)
    msg = cv.effort_command_msg([0.0, 0.0, 0.0])
    msg.data = np.array([np.nan, 1.0, 2.0])
    with pytest.raises(MessageError, match='not finite'):
        cv.effort_command_array(msg, 3)
    # ros2_control's forward command controller: all NaN = "no command yet".
    msg.data = np.full(3, np.nan)
    assert cv.effort_command_array(msg, 3) is None


@given(t=times, n=st.integers(min_value=2, max_value=40), data=st.data())
def test_beam_cloud_roundtrip(t: float, n: int, data: st.DataObject) -> None:
    r = np.linspace(0.0, 1.0, n)
    u = data.draw(hnp.arrays(np.float64, n, elements=finite))
    u_dot = data.draw(hnp.arrays(np.float64, n, elements=finite))
    msg = through_cdr(cv.beam_cloud_msg(t, r, u, u_dot), 'sensor_msgs/msg/PointCloud2')
    field = cv.beam_cloud_arrays(msg)
    np.testing.assert_array_equal(field.r, r)
    np.testing.assert_array_equal(field.u, u)
    np.testing.assert_array_equal(field.u_dot, u_dot)
    assert field.t == cv.stamp_to_seconds(cv.stamp_from_seconds(t))
    assert msg.header.frame_id == BEAM_FRAME
    assert (msg.height, msg.width, msg.point_step) == (1, n, 40)


def test_beam_cloud_xyz_are_float32_for_viewers() -> None:
    msg = cv.beam_cloud_msg(0.0, [0.0, 0.5, 1.0], [0.0, 1e-3, 4e-3], [0.0, 0.0, 0.0])
    fields = {f.name: (f.offset, f.datatype, f.count) for f in msg.fields}
    assert fields == {'x': (0, 7, 1), 'y': (4, 7, 1), 'z': (8, 7, 1),
                      'r': (16, 8, 1), 'u': (24, 8, 1), 'u_dot': (32, 8, 1)}
    points = np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(3, 10)
    np.testing.assert_allclose(points[:, 0], [0.0, 0.5, 1.0])
    np.testing.assert_allclose(points[:, 1], [0.0, 1e-3, 4e-3], rtol=1e-7)
    np.testing.assert_array_equal(points[:, 2], 0.0)


def test_bad_beam_cloud() -> None:
    msg = cv.beam_cloud_msg(0.0, [0.0, 1.0], [0.0, 1.0], [0.0, 0.0])
    msg.fields = [f for f in msg.fields if f.name != 'u_dot']
    with pytest.raises(MessageError, match="needs a float64 field 'u_dot'"):
        cv.beam_cloud_arrays(msg)
    msg = cv.beam_cloud_msg(0.0, [0.0, 1.0], [0.0, 1.0], [0.0, 0.0])
    msg.width = 3
    with pytest.raises(MessageError, match='has 80 bytes, expected 3 points x 40 bytes'):
        cv.beam_cloud_arrays(msg)
    with pytest.raises(MessageError, match='beam u needs 2 values'):
        cv.beam_cloud_msg(0.0, [0.0, 1.0], [0.0], [0.0, 0.0])


@given(t=times, length=st.floats(min_value=0.1, max_value=10), deflection=finite)
def test_tip_roundtrip(t: float, length: float, deflection: float) -> None:
    msg = through_cdr(cv.tip_msg(t, length, deflection), 'geometry_msgs/msg/PointStamped')
    tip = cv.tip_values(msg)
    assert (tip.length, tip.deflection, msg.point.z) == (length, deflection, 0.0)
    assert msg.header.frame_id == BEAM_FRAME


@given(t=times, moment=finite, shear=finite)
def test_root_wrench_roundtrip(t: float, moment: float, shear: float) -> None:
    msg = through_cdr(cv.root_wrench_msg(t, moment, shear), 'geometry_msgs/msg/WrenchStamped')
    wrench = cv.root_wrench_values(msg)
    assert (wrench.moment, wrench.shear) == (moment, shear)
    w = msg.wrench
    assert (w.torque.z, w.force.y) == (moment, shear)
    assert (w.force.x, w.force.z, w.torque.x, w.torque.y) == (0.0, 0.0, 0.0, 0.0)


def test_root_wrench_signs_of_a_static_tip_load() -> None:
    # Cantilever with tip load P along +y: u = P r²(3l − r)/(6 EI), so EI u''(0) = P l and
    # EI u'''(0) = −P. The contract's torque.z is +P l and force.y is −P (module docstring).
    P, length = 2.0, 1.0
    msg = cv.root_wrench_msg(0.0, moment=P * length, shear=-P)
    assert msg.wrench.torque.z > 0
    assert msg.wrench.force.y < 0


def test_nan_in_point_messages_raise() -> None:
    with pytest.raises(MessageError, match='root wrench is not finite'):
        cv.root_wrench_msg(0.0, float('nan'), 0.0)
    msg = cv.tip_msg(0.0, 1.0, 0.0)
    msg.point.y = float('nan')
    with pytest.raises(MessageError, match='beam tip is not finite'):
        cv.tip_values(msg)


def test_every_contract_type_has_a_builder() -> None:
    built = {
        'sensor_msgs/msg/JointState': cv.joint_state_msg(0.0, JOINTS, [0.0] * 3),
        'std_msgs/msg/Float64MultiArray': cv.effort_command_msg([0.0] * 3),
        'rosgraph_msgs/msg/Clock': cv.clock_msg(0.0),
        'sensor_msgs/msg/PointCloud2': cv.beam_cloud_msg(0.0, [0.0, 1.0], [0, 0], [0, 0]),
        'geometry_msgs/msg/PointStamped': cv.tip_msg(0.0, 1.0, 0.0),
        'geometry_msgs/msg/WrenchStamped': cv.root_wrench_msg(0.0, 0.0, 0.0),
    }
    assert {topic.type for topic in TOPICS} == set(built)
    for type_name, msg in built.items():
        assert serialize(msg, type_name)[:4] == b'\x00\x01\x00\x00'  # plain CDR, little endian

"""The direct CDR packers write exactly the bytes of rosbags' generic serialiser, and the
direct readers read exactly what rosbags' deserialiser reads."""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.cdr import (
    clock_cdr,
    finite_rows,
    float64_multi_array_cdr,
    float64_multi_array_columns,
    joint_state_cdr,
    joint_state_columns,
    pack_message,
    parse_joint_state,
    parse_point_cloud2,
    point_cloud2_cdr,
    point_stamped_columns,
    rows_all,
    uniform_rows,
    wrench_stamped_columns,
)
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import deserialize, message_class, typestore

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
    assert message_class('geometry_msgs/msg/PoseStamped') is not None
    assert pack_message(object(), 'geometry_msgs/msg/PoseStamped') is None


def _header(sec, nanosec, frame):
    store = typestore().types
    return store['std_msgs/msg/Header'](
        stamp=store['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame)


stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


@given(stamps, texts, st.lists(floats, min_size=3, max_size=3))
def test_point_stamped_bytes_equal_rosbags(stamp, frame, xyz):
    store = typestore().types
    msg = store['geometry_msgs/msg/PointStamped'](
        header=_header(*stamp, frame), point=store['geometry_msgs/msg/Point'](*xyz))
    assert pack_message(msg, 'geometry_msgs/msg/PointStamped') == reference(
        msg, 'geometry_msgs/msg/PointStamped')


@given(stamps, texts, st.lists(floats, min_size=6, max_size=6))
def test_wrench_stamped_bytes_equal_rosbags(stamp, frame, values):
    store = typestore().types
    vector = store['geometry_msgs/msg/Vector3']
    wrench = store['geometry_msgs/msg/Wrench'](force=vector(*values[:3]),
                                               torque=vector(*values[3:]))
    msg = store['geometry_msgs/msg/WrenchStamped'](header=_header(*stamp, frame), wrench=wrench)
    assert pack_message(msg, 'geometry_msgs/msg/WrenchStamped') == reference(
        msg, 'geometry_msgs/msg/WrenchStamped')


@given(stamps, texts, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.lists(st.tuples(texts, st.integers(0, 2**32 - 1), st.integers(0, 255),
                          st.integers(0, 2**32 - 1)), max_size=4),
       st.booleans(), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.binary(max_size=50), st.booleans())
def test_point_cloud2_bytes_equal_rosbags(stamp, frame, height, width, fields, big, step, row,
                                          data, dense):
    store = typestore().types
    field = store['sensor_msgs/msg/PointField']
    msg = store['sensor_msgs/msg/PointCloud2'](
        header=_header(*stamp, frame), height=height, width=width,
        fields=[field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields],
        is_bigendian=big, point_step=step, row_step=row,
        data=np.frombuffer(data, dtype=np.uint8), is_dense=dense)
    assert pack_message(msg, 'sensor_msgs/msg/PointCloud2') == reference(
        msg, 'sensor_msgs/msg/PointCloud2')


def test_the_field_messages_pack_like_rosbags():
    r = np.linspace(0.0, 1.0, 21)
    cases = [
        (conversions.beam_cloud_msg(0.25, r, 1e-3 * r**2, -2e-3 * r),
         'sensor_msgs/msg/PointCloud2'),
        (conversions.tip_msg(0.25, 1.0, 4.4e-3), 'geometry_msgs/msg/PointStamped'),
        (conversions.root_wrench_msg(0.25, 0.1, -0.4), 'geometry_msgs/msg/WrenchStamped'),
    ]
    for msg, type_name in cases:
        if not hasattr(msg, '__msgtype__'):
            pytest.skip('rosidl classes: rclpy serialises')
        assert pack_message(msg, type_name) == reference(msg, type_name)


def _same(read, expected):
    np.testing.assert_array_equal(np.asarray(read), np.asarray(expected, dtype=np.float64))


@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1), texts,
       st.lists(texts, max_size=5), vectors, vectors, vectors)
def test_parse_joint_state_reads_what_rosbags_reads(sec, nanosec, frame, names, position,
                                                    velocity, effort):
    data = joint_state_cdr(sec, nanosec, frame, names, position, velocity, effort)
    msg = deserialize(data, JOINT_STATE)
    fields = parse_joint_state(data)
    assert fields is not None
    assert (fields.sec, fields.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert fields.frame_id == msg.header.frame_id
    assert list(fields.names) == list(msg.name)
    for key in ('position', 'velocity', 'effort'):
        _same(getattr(fields, key), getattr(msg, key))


@given(st.binary(max_size=80))
def test_parse_joint_state_refuses_what_rosbags_refuses(data):
    # Arbitrary bytes: where the direct reader answers, rosbags reads the same message.
    fields = parse_joint_state(b'\x00\x01\x00\x00' + data)
    if fields is None:
        return
    msg = deserialize(b'\x00\x01\x00\x00' + data, JOINT_STATE)
    assert list(fields.names) == list(msg.name)
    _same(fields.position, msg.position)


def _cloud_as_rosbags_reads_it(msg):
    stamp = msg.header.stamp
    return (stamp.sec, stamp.nanosec, msg.header.frame_id, msg.height, msg.width,
            tuple((f.name, f.offset, f.datatype, f.count) for f in msg.fields),
            bool(msg.is_bigendian), msg.point_step, msg.row_step,
            np.asarray(msg.data, dtype=np.uint8).tobytes(), bool(msg.is_dense))


@given(stamps, texts, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.lists(st.tuples(texts, st.integers(0, 2**32 - 1), st.integers(0, 255),
                          st.integers(0, 2**32 - 1)), max_size=4),
       st.booleans(), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.binary(max_size=50), st.booleans())
def test_parse_point_cloud2_reads_what_rosbags_reads(stamp, frame, height, width, fields, big,
                                                     step, row, data, dense):
    packed = point_cloud2_cdr(*stamp, frame, height, width, fields, big, step, row, data, dense)
    read = parse_point_cloud2(packed)
    assert read is not None
    assert (*read[:9], read.data.tobytes(), read.is_dense) == _cloud_as_rosbags_reads_it(
        deserialize(packed, 'sensor_msgs/msg/PointCloud2'))


def test_parse_point_cloud2_refuses_damaged_clouds():
    # Every single-byte change of a beam cloud: the direct reader answers only where rosbags
    # reads the same message, and refuses (None) truncated or padded bytes.
    r = np.linspace(0.0, 1.0, 5)
    msg = conversions.beam_cloud_msg(0.25, r, 1e-3 * r**2, -2e-3 * r)
    data = pack_message(msg, 'sensor_msgs/msg/PointCloud2')
    assert data is not None
    assert parse_point_cloud2(data[:-1]) is None
    assert parse_point_cloud2(data + b'\x00') is None
    answered = 0
    for at in range(len(data)):
        for value in (0x00, 0x07, 0xff, data[at] ^ 0x01):
            damaged = bytearray(data)
            damaged[at] = value
            read = parse_point_cloud2(bytes(damaged))
            if read is None:
                continue
            answered += 1
            expected = _cloud_as_rosbags_reads_it(
                deserialize(bytes(damaged), 'sensor_msgs/msg/PointCloud2'))
            assert (*read[:9], read.data.tobytes(), read.is_dense) == expected
    assert answered > len(data)  # the stamp, names and point bytes change freely


def test_truncated_joint_state_goes_to_the_generic_deserialiser():
    data = joint_state_cdr(1, 2, 'base_link', ['a', 'b'], [1.0, 2.0], [], [])
    assert parse_joint_state(data[:-3]) is None
    assert parse_joint_state(b'\x00\x00\x00\x00' + data[4:]) is None  # big endian
    with pytest.raises(MessageError):
        conversions.joint_state_cdr_arrays(data[:-3], ('a', 'b'))


names3 = st.lists(st.sampled_from(['joint1', 'joint2', 'joint3', 'extra']), min_size=1,
                  max_size=4, unique=True)


@given(names3, st.lists(st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999),
                                  st.lists(floats, min_size=12, max_size=12)),
                        min_size=1, max_size=6), st.booleans(), st.booleans())
def test_joint_state_columns_equal_message_by_message(names, rows, with_velocity, with_effort):
    n = len(names)
    messages = [joint_state_cdr(sec, ns, 'base_link', names, v[:n],
                                v[4:4 + n] if with_velocity else [],
                                v[8:8 + n] if with_effort else []) for sec, ns, v in rows]
    columns = joint_state_columns(messages)
    assert columns is not None
    assert columns.names == tuple(names)
    for k, data in enumerate(messages):
        msg = deserialize(data, JOINT_STATE)
        assert columns.stamp_ns[k] == conversions.stamp_to_ns(msg.header.stamp)
        _same(columns.position[k], msg.position)
        _same(columns.velocity[k], msg.velocity)
        _same(columns.effort[k], msg.effort)


def test_joint_state_columns_need_one_layout():
    a = joint_state_cdr(0, 0, 'base_link', ['joint1'], [1.0], [], [])
    b = joint_state_cdr(0, 1, 'base_link', ['joint2'], [1.0], [], [])
    c = joint_state_cdr(0, 2, 'base_link', ['joint1', 'joint2'], [1.0, 2.0], [], [])
    assert joint_state_columns([a, b]) is None
    assert joint_state_columns([a, c]) is None
    assert joint_state_columns([a, a]) is not None


@given(st.lists(st.lists(floats, min_size=3, max_size=3), min_size=1, max_size=5))
def test_float64_multi_array_columns_equal_message_by_message(rows):
    messages = [float64_multi_array_cdr(row) for row in rows]
    columns = float64_multi_array_columns(messages)
    assert columns is not None
    for k, data in enumerate(messages):
        _same(columns[k], deserialize(data, MULTI_ARRAY).data)
    assert float64_multi_array_columns([float64_multi_array_cdr([1.0], [('x', 1, 1)])]) is None
    assert float64_multi_array_columns([messages[0], float64_multi_array_cdr([1.0])]) is None


@given(st.lists(st.tuples(stamps, st.lists(floats, min_size=6, max_size=6)), min_size=1,
                max_size=5), texts)
def test_stamped_columns_equal_message_by_message(rows, frame):
    store = typestore().types
    vector = store['geometry_msgs/msg/Vector3']
    points, wrenches = [], []
    for stamp, v in rows:
        points.append(reference(store['geometry_msgs/msg/PointStamped'](
            header=_header(*stamp, frame), point=store['geometry_msgs/msg/Point'](*v[:3])),
            'geometry_msgs/msg/PointStamped'))
        wrenches.append(reference(store['geometry_msgs/msg/WrenchStamped'](
            header=_header(*stamp, frame), wrench=store['geometry_msgs/msg/Wrench'](
                force=vector(*v[:3]), torque=vector(*v[3:]))), 'geometry_msgs/msg/WrenchStamped'))
    p = point_stamped_columns(points)
    w = wrench_stamped_columns(wrenches)
    assert p is not None
    assert w is not None
    assert p.frame_id == w.frame_id == frame
    for k, (stamp, v) in enumerate(rows):
        assert p.stamp_ns[k] == w.stamp_ns[k] == stamp[0] * 1_000_000_000 + stamp[1]
        _same(p.values[k], v[:3])
        _same(w.values[k], v)


def test_uniform_rows_find_any_changed_fixed_byte() -> None:
    # Every byte outside the stamp and the values is compared (as wide words: each one).
    message = joint_state_cdr(1, 2, 'base', ['a', 'bb', 'ccc'], [1.0, 2.0, 3.0], [4.0] * 3,
                              [5.0] * 3)
    layout = [(4, 8), (60, 24), (92, 24), (124, 24)]  # stamp, position, velocity, effort
    rows = np.frombuffer(message * 3, dtype=np.uint8).reshape(3, -1).copy()
    assert uniform_rows(rows, layout) is not None
    variable = np.zeros(len(message), dtype=bool)
    for offset, size in layout:
        variable[offset:offset + size] = True
    for at in range(len(message)):
        changed = rows.copy()
        changed[2, at] ^= 0x40
        assert (uniform_rows(changed, layout) is None) == (not variable[at]), at


@given(st.lists(st.lists(st.sampled_from([0.0, 1.5, np.nan, np.inf, -np.inf]), min_size=3,
                         max_size=3), max_size=6),
       st.integers(0, 4))
def test_finite_rows_are_numpys_all_of_isfinite(values: list[list[float]], width: int) -> None:
    a = np.array(values, dtype=np.float64).reshape(-1, 3)
    b = np.ones((a.shape[0], width))
    if a.shape[0]:
        b[0, :] = np.nan
    assert finite_rows(a, b).tolist() == (np.isfinite(a).all(axis=1)
                                          & np.isfinite(b).all(axis=1)).tolist()
    assert rows_all(np.isfinite(a)).tolist() == np.isfinite(a).all(axis=1).tolist()

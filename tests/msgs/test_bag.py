"""rosbag2 bags: write → read with rosbags and, independently, with mcap + mcap-ros2-support."""

from pathlib import Path
import sqlite3

import numpy as np
import pytest
import yaml

from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.bag.writer import BagWriter
from flexbeam_msgs_py.errors import BagError
from flexbeam_msgs_py.messages import serialize, typestore
from flexbeam_msgs_py.topics import TOPICS, absolute

JOINTS = ('joint1', 'joint2', 'joint3')
N_STEPS = 50
# Jazzy's rosbag2 decoder (rosbag2_storage/yaml.hpp, version 9) reads these (ros2-notes 4).
TOP_LEVEL_V9 = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                'relative_file_paths', 'files', 'compression_format', 'compression_mode',
                'custom_data', 'ros_distro', 'topics_with_message_count'}
TOPIC_V9 = {'name', 'type', 'serialization_format', 'offered_qos_profiles',
            'type_description_hash'}
QOS_V9 = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
          'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def run_messages(n: int = N_STEPS) -> list[tuple[str, int, object]]:
    """A deterministic message stream of every contract topic, as a 1 kHz run records it."""
    out: list[tuple[str, int, object]] = []
    r = np.linspace(0.0, 1.0, 5)
    for k in range(n):
        t = k / 1000.0
        ns = cv.seconds_to_ns(t)
        theta = np.array([2.2, 1.7, 0.2]) + 1e-3 * k
        out.append(('/clock', ns, cv.clock_msg(t)))
        out.append(('/joint_states', ns, cv.joint_state_msg(t, JOINTS, theta, theta / 10,
                                                            [1.0, 2.0, 3.0])))
        out.append(('/effort_controller/commands', ns, cv.effort_command_msg(theta * 2)))
        out.append(('/flexbeam/estimate/joint_states', ns,
                    cv.joint_state_msg(t, JOINTS, theta + 0.05, theta / 10)))
        if k % 10 == 0:
            for kind in ('truth', 'estimate'):
                u = 1e-3 * np.sin(k + r)
                out.append((f'/flexbeam/{kind}/beam', ns, cv.beam_cloud_msg(t, r, u, 2 * u)))
                out.append((f'/flexbeam/{kind}/tip', ns, cv.tip_msg(t, 1.0, float(u[-1]))))
                out.append((f'/flexbeam/{kind}/root_wrench', ns,
                            cv.root_wrench_msg(t, 0.1 * k, -0.2 * k)))
    return out


def write_bag(path: Path, storage: str = 'mcap') -> list[tuple[str, int, object]]:
    messages = run_messages()
    with BagWriter(path, storage=storage) as bag:
        for topic in TOPICS:
            bag.add_topic(absolute(topic.name), topic.type, topic.qos)
        bag.set_custom_data('flexbeam.parameters', 'beam:\n  modes: 8\n')
        for name, ns, msg in messages:
            bag.write(name, ns, msg)
    return messages


def types_by_topic() -> dict[str, str]:
    return {absolute(t.name): t.type for t in TOPICS}


@pytest.fixture(scope='module')
def bag_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp('bags') / 'run'
    write_bag(path)
    return path


def test_roundtrip_with_rosbags(bag_dir: Path) -> None:
    expected = run_messages()
    types = types_by_topic()
    with BagReader(bag_dir) as bag:
        assert bag.topics == types
        got = list(bag.raw_messages())
        assert bag.custom_data == {'flexbeam.parameters': 'beam:\n  modes: 8\n'}
        counts = bag.message_counts
    assert len(got) == len(expected)
    # Time order; within a time, the order written.
    assert [ns for _, ns, _ in got] == sorted(ns for _, ns, _ in expected)
    by_topic: dict[str, list[bytes]] = {}
    for topic, _, data in got:
        by_topic.setdefault(topic, []).append(bytes(data))
    for topic in types:
        want = [serialize(m, types[topic]) for name, _, m in expected if name == topic]
        assert by_topic[topic] == want, topic
        assert counts[topic] == len(want)


def test_values_decode_equal(bag_dir: Path) -> None:
    with BagReader(bag_dir) as bag:
        states = [cv.joint_state_arrays(m, JOINTS)
                  for _, _, m in bag.messages(['/joint_states'])]
        beams = [cv.beam_cloud_arrays(m) for _, _, m in bag.messages(['/flexbeam/truth/beam'])]
    assert len(states) == N_STEPS
    np.testing.assert_array_equal(states[7].position, np.array([2.2, 1.7, 0.2]) + 7e-3)
    assert states[7].t == 0.007
    r = np.linspace(0.0, 1.0, 5)
    np.testing.assert_array_equal(beams[2].u, 1e-3 * np.sin(20 + r))


def test_metadata_has_every_jazzy_v9_field(bag_dir: Path) -> None:
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert set(info) >= TOP_LEVEL_V9
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['message_count'] == len(run_messages())
    assert info['relative_file_paths'] == ['run.mcap']
    assert set(info['files'][0]) == {'path', 'starting_time', 'duration', 'message_count'}
    hashes = {'sensor_msgs/msg/JointState':
              'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e',
              'rosgraph_msgs/msg/Clock':
              'RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564'}
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert set(meta) >= TOPIC_V9
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        if meta['type'] in hashes:
            assert meta['type_description_hash'] == hashes[meta['type']]
        (qos,) = meta['offered_qos_profiles']
        assert set(qos) == QOS_V9
        assert (qos['history'], qos['reliability'], qos['durability']) == (
            'keep_last', 'reliable', 'volatile')
        assert qos['depth'] == (1 if meta['name'] == '/clock' else 10)


def test_mcap_reads_independently(bag_dir: Path) -> None:
    # The foxglove mcap reader + ROS 2 decoder, no rosbags involved.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    expected = run_messages()
    with (bag_dir / 'run.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
    assert header.profile == 'ros2'
    assert summary is not None
    assert summary.statistics is not None
    assert summary.statistics.message_count == len(expected)
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {chunk.compression for chunk in summary.chunk_indexes} == {'zstd'}
    for channel in summary.channels.values():
        qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert qos[0]['reliability'] == 'reliable'
    counts: dict[str, int] = {}
    for schema, channel, message, msg in decoded:
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert schema.name == types_by_topic()[channel.topic]
        if channel.topic == '/effort_controller/commands' and message.log_time == 3_000_000:
            np.testing.assert_array_equal(msg.data, (np.array([2.2, 1.7, 0.2]) + 3e-3) * 2)
        if channel.topic == '/flexbeam/truth/root_wrench' and message.log_time == 10_000_000:
            assert (msg.wrench.torque.z, msg.wrench.force.y) == (1.0, -2.0)
    assert counts == {t: sum(1 for n, _, _ in expected if n == t) for t in types_by_topic()}


def test_sqlite3_bag_reads(tmp_path: Path) -> None:
    write_bag(tmp_path / 'lite', storage='sqlite3')
    assert (tmp_path / 'lite' / 'lite.db3').is_file()
    with sqlite3.connect(tmp_path / 'lite' / 'lite.db3') as db:
        assert db.execute('select count(*) from messages').fetchone()[0] == len(run_messages())
    with BagReader(tmp_path / 'lite') as bag:
        assert sum(1 for _ in bag.messages(['/clock'])) == N_STEPS


def test_bare_mcap_reads(bag_dir: Path) -> None:
    with BagReader(bag_dir / 'run.mcap') as bag:
        assert bag.topics == types_by_topic()
        times = [cv.clock_seconds(m) for _, _, m in bag.messages(['/clock'])]
    assert times == [k / 1000.0 for k in range(N_STEPS)]


def test_existing_directory_is_refused_unless_overwrite(tmp_path: Path) -> None:
    write_bag(tmp_path / 'b')
    with pytest.raises(BagError, match='exists already; pass --overwrite'):
        BagWriter(tmp_path / 'b')
    BagWriter(tmp_path / 'b', overwrite=True).close()
    with BagReader(tmp_path / 'b') as bag:
        assert bag.topics == {}
    (tmp_path / 'notes').mkdir()
    (tmp_path / 'notes' / 'thesis.tex').write_text('x')
    with pytest.raises(BagError, match=r"not replacing a directory that holds \['thesis.tex'\]"):
        BagWriter(tmp_path / 'notes', overwrite=True)
    assert (tmp_path / 'notes' / 'thesis.tex').exists()


@pytest.mark.parametrize(('make', 'match'), [
    (lambda p: None, 'does not exist'),
    (lambda p: p.mkdir(), 'has no metadata.yaml'),
    (lambda p: (p.mkdir(), (p / 'p.mcap').write_bytes(b'\x89MCAP0\r\n')),
     'no metadata.yaml .*flexbeam bag repair'),
    (lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}')),
     'cannot be read'),
])
def test_missing_or_corrupt_bag(tmp_path: Path, make: object, match: str) -> None:
    path = tmp_path / 'p'
    make(path)  # type: ignore[operator]
    with pytest.raises(BagError, match=match):
        BagReader(path)


def test_truncated_mcap_is_a_bag_error_that_points_to_repair(bag_dir: Path,
                                                             tmp_path: Path) -> None:
    data = (bag_dir / 'run.mcap').read_bytes()
    broken = tmp_path / 'cut.mcap'
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=rf'cut\.mcap.*try: flexbeam bag repair {tmp_path}\)$'
                       ), BagReader(broken) as bag:
        list(bag.raw_messages())
    # A directory with its metadata.yaml but an unclosed file, too; a closed one is not.
    directory = tmp_path / 'run'
    directory.mkdir()
    (directory / 'metadata.yaml').write_bytes((bag_dir / 'metadata.yaml').read_bytes())
    (directory / 'run.mcap').write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=rf'try: flexbeam bag repair {directory}\)$'):
        BagReader(directory)
    (directory / 'run.mcap').write_bytes(data[:-100] + data[-8:])
    with pytest.raises(BagError) as closed:
        BagReader(directory)
    assert 'repair' not in str(closed.value)


def test_missing_topic_and_wrong_type(bag_dir: Path) -> None:
    with BagReader(bag_dir) as bag:
        with pytest.raises(BagError, match=r"has no topic /tf; it has \['/clock'"):
            list(bag.messages(['/tf']))
        with pytest.raises(BagError, match='has type sensor_msgs/msg/JointState, expected '
                                           'std_msgs/msg/Float64MultiArray'):
            bag.require({'/joint_states': 'std_msgs/msg/Float64MultiArray'})
        bag.require(types_by_topic())


def test_writer_errors(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'w') as bag:
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        with pytest.raises(BagError, match='topic /clock added twice'):
            bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        with pytest.raises(BagError, match='topic /tf was not added'):
            bag.write('/tf', 0, cv.clock_msg(0.0))
    assert bag.closed
    with pytest.raises(BagError, match='is closed'):
        bag.write_raw('/clock', 0, b'')
    bag.close()  # idempotent


def test_streaming_flushes_chunks_before_close(tmp_path: Path) -> None:
    # Chunks reach the disk as they fill (about 1 MiB), so memory stays flat in the duration.
    bag = BagWriter(tmp_path / 's', compress=False)
    bag.add_topic('/flexbeam/truth/beam', 'sensor_msgs/msg/PointCloud2')
    r = np.linspace(0.0, 1.0, 1000)
    msg = cv.beam_cloud_msg(0.0, r, r, r)
    for k in range(100):  # 100 x 40 kB = 4 MB
        bag.write('/flexbeam/truth/beam', k, msg)
    assert (tmp_path / 's' / 's.mcap').stat().st_size > 2_000_000
    bag.close()


def _jazzy_definitions(store: object) -> bool:
    # rosbags' Jazzy store defines exactly these types, field by field (neighbouring
    # distributions add, drop or change some: VelocityStamped, Marker, Log, nav_msgs Goals).
    from rosbags.typesys import Stores, get_typestore

    return getattr(store, 'fielddefs', None) == get_typestore(Stores.ROS2_JAZZY).fielddefs


def test_typestore_is_jazzy() -> None:
    from rosbags.typesys import Stores, get_typestore

    assert _jazzy_definitions(typestore())
    # The check tells Jazzy from its neighbours, so it fails if the store is another one.
    for other in (Stores.ROS2_HUMBLE, Stores.ROS2_IRON, Stores.ROS2_KILTED):
        assert not _jazzy_definitions(get_typestore(other)), other
    assert 'geometry_msgs/msg/VelocityStamped' in typestore().types  # new in Jazzy
    # A hash a real Jazzy system reports (docs: ros2-notes §4), from the store's definitions.
    assert typestore().hash_rihs01('sensor_msgs/msg/JointState') == (
        'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e')


def test_bag_says_jazzy_and_keeps_custom_data_beside_it_while_open(tmp_path: Path) -> None:
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    from flexbeam_msgs_py.bag.writer import CUSTOM_DATA_FILE

    bag = BagWriter(tmp_path / 'open')
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    bag.set_custom_data('flexbeam.parameters', 'beam:\n  modes: 8\n')
    bag.set_custom_data('other', 'x')
    # While the bag is open (a killed run leaves it so) the side file holds custom_data.
    side = tmp_path / 'open' / CUSTOM_DATA_FILE
    assert yaml.safe_load(side.read_text()) == {'flexbeam.parameters': 'beam:\n  modes: 8\n',
                                                 'other': 'x'}
    bag.write('/clock', 0, cv.clock_msg(0.0))
    bag.close()
    assert not side.exists()
    info = yaml.safe_load((tmp_path / 'open' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['ros_distro'] == 'jazzy'
    assert info['custom_data'] == {'flexbeam.parameters': 'beam:\n  modes: 8\n', 'other': 'x'}
    with (tmp_path / 'open' / 'open.mcap').open('rb') as f:
        records = list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)
    (stored,) = [r for r in records if isinstance(r, Metadata)]
    assert yaml.safe_load(stored.metadata['serialized_metadata'])['custom_data'] == info[
        'custom_data']

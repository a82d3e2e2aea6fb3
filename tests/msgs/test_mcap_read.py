"""The fast MCAP reader gives rosbags' messages per topic, or None where rosbags must decide."""

from pathlib import Path

import numpy as np
import pytest

from flexbeam_msgs_py import conversions, mcap_read
from flexbeam_msgs_py.bag import BagReader, BagWriter, read_custom_data
from flexbeam_msgs_py.errors import BagError
from flexbeam_msgs_py.mcap_read import custom_data, open_mcap_bag

PAPER = Path(__file__).resolve().parents[2] / 'bags' / 'paper'
JOINTS = ('joint1', 'joint2', 'joint3')


def rosbags_messages(path: Path) -> tuple[dict[str, str], dict[str, tuple[list, list]]]:
    with BagReader(path) as reader:
        types = reader.topics
        out: dict[str, tuple[list, list]] = {topic: ([], []) for topic in types}
        for topic, t_ns, data in reader.raw_messages(list(types)):
            out[topic][0].append(t_ns)
            out[topic][1].append(bytes(data))
    return types, out


def assert_same_as_rosbags(path: Path) -> None:
    types, expected = rosbags_messages(path)
    bag = open_mcap_bag(path)
    assert bag is not None
    assert bag.topics == types
    got = bag.read(list(types))
    assert got is not None
    for topic, (times, payloads) in expected.items():
        assert got[topic].log_ns.tolist() == times
        assert got[topic].payloads() == payloads
        rows = got[topic].rows()
        if rows is not None:
            assert [row.tobytes() for row in rows] == payloads


def write_bag(path: Path, stamps_ns: list[int], *, compress: bool = True,
              storage: str = 'mcap') -> Path:
    # JointStates (and every other one a command) in the given log-time order, with ties.
    with BagWriter(path, compress=compress, storage=storage) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        writer.add_topic('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray')
        for k, t_ns in enumerate(stamps_ns):
            msg = conversions.joint_state_msg(t_ns / 1e9, JOINTS, [k, 0.5, -1.0], [0.0] * 3,
                                              None if k % 3 else [1.0, 2.0, 3.0])
            writer.write('/joint_states', t_ns, msg)
            if k % 2:
                writer.write('/effort_controller/commands', t_ns,
                             conversions.effort_command_msg([0.1 * k, 0.0, 0.0]))
    return path


@pytest.fixture(params=['stream reader', 'rosbags decompress'])
def zstd_path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    # Each zstd chunk through zstandard's stream reader into the buffer (where installed),
    # and through rosbags' own decompress (a bytes object, copied): the same results.
    if request.param == 'rosbags decompress':
        monkeypatch.setattr(mcap_read, '_ZSTD_READER', None)
    elif mcap_read._ZSTD_READER is None:
        pytest.skip('zstandard is not installed')
    return str(request.param)


def test_paper_bag_equals_rosbags(zstd_path: str) -> None:
    assert_same_as_rosbags(PAPER)
    assert_same_as_rosbags(PAPER / 'paper.mcap')  # bare .mcap: types from the channels


@pytest.mark.parametrize('compress', [True, False])
def test_out_of_order_and_equal_log_times_come_in_rosbags_order(tmp_path: Path, compress: bool,
                                                                 zstd_path: str) -> None:
    rng = np.random.default_rng(3)
    stamps = (rng.integers(0, 50, 300) * 1_000_000).tolist()  # many ties, any order
    assert_same_as_rosbags(write_bag(tmp_path / 'bag', stamps, compress=compress))


def test_sqlite3_truncated_and_corrupt_bags_are_left_to_rosbags(tmp_path: Path) -> None:
    stamps = list(range(0, 200_000_000, 1_000_000))
    assert open_mcap_bag(write_bag(tmp_path / 'sqlite', stamps, storage='sqlite3')) is None
    good = write_bag(tmp_path / 'good', stamps)
    (mcap,) = good.glob('*.mcap')
    data = mcap.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[: len(data) // 2])
    assert open_mcap_bag(cut) is None
    corrupt = bytearray(data)
    start = corrupt.index(bytes.fromhex('28b52ffd'))  # the first chunk's zstd frame
    corrupt[start:start + 4] = bytes(4)
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(bytes(corrupt))
    bag = open_mcap_bag(broken)
    assert bag is not None  # the summary is intact ...
    assert bag.read(['/joint_states']) is None  # ... the chunk is not
    assert open_mcap_bag(tmp_path / 'missing') is None


def test_custom_data_is_read_custom_data_and_follows_the_file(tmp_path: Path) -> None:
    bag = open_mcap_bag(PAPER)
    assert bag is not None
    assert bag.custom_data == read_custom_data(PAPER) == custom_data(PAPER)
    assert 'flexbeam.parameters' in bag.custom_data
    path = write_bag(tmp_path / 'bag', [0, 1_000_000])
    assert custom_data(path) == read_custom_data(path) == {}
    metadata = path / 'metadata.yaml'
    text = metadata.read_text(encoding='utf-8')
    metadata.write_text(text.replace('custom_data:', 'custom_data:\n    key: 1.5\n    other:'),
                        encoding='utf-8')
    assert custom_data(path) == read_custom_data(path)
    assert custom_data(path)['key'] == '1.5'
    assert custom_data(tmp_path / 'missing') == {}


@pytest.mark.parametrize('compression', ['LZ4', 'NONE', 'ZSTD'])
def test_other_writers_small_chunks_and_ties_across_chunks(tmp_path: Path,
                                                           compression: str) -> None:
    # A bare .mcap of the `mcap` package's writer (not rosbags'): lz4 / uncompressed / zstd
    # chunks of ~2 kB, so equal log times fall in different chunks and out of order.
    mcap_writer = pytest.importorskip('mcap.writer')
    from mcap.reader import make_reader

    (source,) = write_bag(tmp_path / 'source', [0]).glob('*.mcap')
    with source.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    rng = np.random.default_rng(5)
    path = tmp_path / 'other.mcap'
    with path.open('wb') as stream:
        writer = mcap_writer.Writer(stream, chunk_size=2048,
                                    compression=getattr(mcap_writer.CompressionType, compression))
        writer.start(profile='ros2', library='test')
        channels = {}
        for topic, type_name in (('/joint_states', 'sensor_msgs/msg/JointState'),
                                 ('/effort_controller/commands',
                                  'std_msgs/msg/Float64MultiArray')):
            schema = schemas[type_name]
            schema_id = writer.register_schema(type_name, schema.encoding, schema.data)
            channels[topic] = writer.register_channel(topic, 'cdr', schema_id)
        for k, t_ns in enumerate((rng.integers(0, 40, 400) * 1_000_000).tolist()):
            if k % 3:
                data = conversions.joint_state_cdr(t_ns / 1e9, JOINTS, [k, 0.0, 1.0])
                writer.add_message(channels['/joint_states'], t_ns, data, t_ns, k)
            else:
                data = conversions.effort_command_cdr([0.1 * k, 0.0, 0.0])
                writer.add_message(channels['/effort_controller/commands'], t_ns, data, t_ns, k)
        writer.finish()
    assert_same_as_rosbags(path)


def _rosbags_or_error(path: Path) -> dict[str, tuple[list, list]] | str:
    try:
        return rosbags_messages(path)[1]
    except BagError as err:
        return str(err)


@pytest.mark.parametrize('seed', range(40))
def test_a_damaged_file_is_read_as_rosbags_reads_it_or_left_to_it(tmp_path: Path, seed: int,
                                                                   zstd_path: str) -> None:
    # Random bytes of the file flipped: where this reader gives messages, rosbags reads the
    # same (where rosbags fails, this reader must leave the bag to it: same error as before),
    # except for the one check not repeated here: rosbags parses the message definitions
    # (schema texts) of the summary, and refuses a bag whose text is damaged.
    rng = np.random.default_rng(seed)
    bag = write_bag(tmp_path / 'bag', (np.arange(120) * 1_000_000).tolist())
    (mcap,) = bag.glob('*.mcap')
    data = bytearray(mcap.read_bytes())
    for at in rng.integers(8, len(data) - 8, 3):
        data[at] ^= int(rng.integers(1, 256))
    mcap.write_bytes(bytes(data))
    opened = open_mcap_bag(bag)
    got = None if opened is None else opened.read(list(opened.topics))
    if got is None:
        return
    expected = _rosbags_or_error(bag)
    if isinstance(expected, str):
        assert 'Could not parse' in expected
        return
    for topic, (times, payloads) in expected.items():
        assert got[topic].log_ns.tolist() == times
        assert got[topic].payloads() == payloads


def test_a_zstd_chunk_decompresses_as_rosbags_decompresses_it() -> None:
    # The stream reader takes one frame; rosbags' decompress several, and no trailing bytes.
    zstd = mcap_read._ZSTD
    if zstd is None:
        pytest.skip('no zstd module of rosbags')
    payload = bytes(range(256)) * 40
    one = zstd.compress(payload)
    out = np.empty(len(payload), dtype=np.uint8)
    assert mcap_read._decompress_into('zstd', memoryview(one), out) == len(payload)
    assert out.tobytes() == payload
    two = np.empty(2 * len(payload), dtype=np.uint8)
    assert mcap_read._decompress_into('zstd', memoryview(one + one), two) == two.size
    assert two.tobytes() == 2 * payload
    short = np.empty(len(payload) - 1, dtype=np.uint8)  # a frame larger than declared
    assert mcap_read._decompress_into('zstd', memoryview(one), short) != short.size
    with pytest.raises(Exception, match='frame'):
        mcap_read._decompress_into('zstd', memoryview(one + b'xx'), out)


def _record(op: int, body: bytes) -> bytes:
    return bytes([op]) + len(body).to_bytes(8, 'little') + body


def test_the_indexed_messages_and_other_records_must_tile_the_chunk() -> None:
    message = _record(0x05, bytes(22 + 4))  # 35 bytes: channel, sequence, times, payload
    other = _record(0x03, bytes(10))  # a schema record, 19 bytes
    chunk = np.frombuffer(message + other + message, dtype=np.uint8)
    check = mcap_read._check_tiling
    check(chunk, np.array([54, 0]), np.array([89, 35]))  # any order of the index entries
    for positions, ends in (([0], [35]),  # the second message is not indexed
                            ([0, 20], [35, 55]),  # overlapping records
                            ([0, 0], [35, 35]),  # one record indexed twice
                            ([0, 54], [35, 90])):  # past the chunk's end
        with pytest.raises(mcap_read._UnhandledError):
            check(chunk, np.array(positions), np.array(ends))


def test_a_damaged_header_length_is_left_to_rosbags(tmp_path: Path) -> None:
    # A header record claiming more bytes than the file has: rosbags' "truncated record"
    # (here a MemoryError before).
    (mcap,) = write_bag(tmp_path / 'bag', [0, 1_000_000]).glob('*.mcap')
    data = bytearray(mcap.read_bytes())
    data[len(mcap_read.MAGIC) + 1:len(mcap_read.MAGIC) + 9] = bytes([0xFF] * 7 + [0x7F])
    mcap.write_bytes(bytes(data))
    assert open_mcap_bag(mcap) is None

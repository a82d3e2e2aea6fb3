"""``BagWriter.write_block``: the bag of writing the same messages one by one, byte for byte."""

from pathlib import Path
import tempfile
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest

from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.bag import BagReader, BagWriter
from flexbeam_msgs_py.errors import BagError
from flexbeam_msgs_py.topics import TOPICS, absolute

JOINTS = ('joint1', 'joint2', 'joint3')
NAMES = {t.name: absolute(t.name) for t in TOPICS}


def period_blocks(first: int, periods: int, points: int = 21, stride: int = 10,
                  ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """One block of ``periods`` 1 kHz periods of every contract topic, in the runner's order."""
    k = np.arange(first, first + periods)
    t = k / 1000.0
    rng = np.random.default_rng(first)
    theta = rng.normal(size=(periods, 3))
    field = k % stride == 0
    tf = t[field]
    r = np.linspace(0.0, 1.0, points)
    u = rng.normal(size=(tf.size, points)) * 1e-3
    tip, moment, shear = rng.normal(size=(3, tf.size))
    return [
        (NAMES['joint_states'], t, cv.joint_state_cdr_rows(t, JOINTS, theta, theta, theta)),
        (NAMES['flexbeam/estimate/joint_states'], t,
         cv.joint_state_cdr_rows(t, JOINTS, theta, theta)),
        (NAMES['effort_controller/commands'], t, cv.effort_command_cdr_rows(theta)),
        (NAMES['clock'], t, cv.clock_cdr_rows(t)),
        (NAMES['flexbeam/truth/beam'], tf, cv.beam_cloud_cdr_rows(tf, r, u, -u)),
        (NAMES['flexbeam/truth/tip'], tf, cv.tip_cdr_rows(tf, 1.0, tip)),
        (NAMES['flexbeam/truth/root_wrench'], tf, cv.root_wrench_cdr_rows(tf, moment, shear)),
        (NAMES['flexbeam/estimate/beam'], tf, cv.beam_cloud_cdr_rows(tf, r, u, u)),
        (NAMES['flexbeam/estimate/tip'], tf, cv.tip_cdr_rows(tf, 1.0, tip)),
        (NAMES['flexbeam/estimate/root_wrench'], tf, cv.root_wrench_cdr_rows(tf, shear, moment)),
    ]


def merged(entries: list[tuple[str, np.ndarray, np.ndarray]]) -> list[tuple[str, int, bytes]]:
    """The messages of a block one by one: by time, ties in the order of the entries."""
    out = [(cv.seconds_to_ns(float(t)), i, j, topic, rows[j].tobytes())
           for i, (topic, times, rows) in enumerate(entries) for j, t in enumerate(times)]
    out.sort(key=lambda m: m[:3])
    return [(topic, ns, data) for ns, _, _, topic, data in out]


def bag_files(path: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


def open_bag(path: Path, **options: Any) -> BagWriter:
    bag = BagWriter(path, **options)
    for topic in TOPICS:
        bag.add_topic(absolute(topic.name), topic.type, topic.qos)
    bag.set_custom_data('flexbeam.parameters', 'beam:\n  modes: 8\n')
    return bag


def blocks_in_ns(entries: list[tuple[str, np.ndarray, np.ndarray]],
                 ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    return [(topic, cv.seconds_to_ns_array(t), rows) for topic, t, rows in entries]


@pytest.mark.parametrize('options', [{}, {'compress': False}, {'direct': False},
                                     {'storage': 'sqlite3'}],
                         ids=['zstd', 'plain', 'rosbags-write', 'sqlite3'])
def test_blocks_write_the_bag_of_single_writes(tmp_path: Path, options: dict[str, Any]) -> None:
    # 2000 periods of 100: about 2.6 MB, so chunks close inside blocks (and between them); a
    # few single writes in between, and a block with out-of-order and tied times.
    blocks = [period_blocks(first, 100) for first in range(0, 2000, 100)]
    odd = [(NAMES['clock'], np.array([5.0, 1.0, 1.0, 3.0]), cv.clock_cdr_rows([5.0, 1, 1, 3])),
           (NAMES['effort_controller/commands'], np.array([1.0, 0.5]),
            cv.effort_command_cdr_rows(np.eye(2, 3)))]
    single_path, block_path = tmp_path / 'single' / 'bag', tmp_path / 'block' / 'bag'
    with open_bag(single_path, **options) as single, open_bag(block_path, **options) as block:
        for index, entries in enumerate([*blocks, odd]):
            for topic, ns, data in merged(entries):
                single.write_raw(topic, ns, data)
            block.write_block(blocks_in_ns(entries))
            if index % 7 == 3:
                data = cv.clock_cdr(0.25)
                single.write_raw(NAMES['clock'], 250_000_000, data)
                block.write_raw(NAMES['clock'], 250_000_000, data)
        assert block.counts == single.counts
    assert bag_files(block_path) == bag_files(single_path)


def test_block_bag_reads_back_with_rosbags_and_mcap(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    blocks = [period_blocks(first, 300) for first in range(0, 1500, 300)]
    with open_bag(path) as bag:
        for entries in blocks:
            bag.write_block(blocks_in_ns(entries))
    expected = [m for entries in blocks for m in merged(entries)]
    with BagReader(path) as reader:
        assert list(reader.raw_messages()) == expected
        counts = reader.message_counts
    assert sum(counts.values()) == len(expected)
    assert counts['/joint_states'] == 1500
    assert counts['/flexbeam/truth/beam'] == 150

    from mcap.reader import make_reader

    with (path / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        assert len(summary.chunk_indexes) >= 2
        assert summary.statistics is not None
        assert summary.statistics.message_count == len(expected)
        topics = {c.id: c.topic for c in summary.channels.values()}
        read = [(topics[m.channel_id], m.log_time, m.data)
                for _, _, m in reader.iter_messages(log_time_order=False)]
    assert read == expected


def test_block_errors(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'e')
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    rows = cv.clock_cdr_rows([0.0, 1.0])
    with pytest.raises(BagError, match='topic /nope was not added'):
        bag.write_block([('/nope', np.array([0, 1]), rows)])
    with pytest.raises(BagError, match='1 times for rows of shape'):
        bag.write_block([('/clock', np.array([0]), rows)])
    with pytest.raises(BagError, match='needs uint8 rows'):
        bag.write_block([('/clock', np.array([0, 1]), rows.astype(np.int16))])
    with pytest.raises(BagError, match='negative receive time'):
        bag.write_block([('/clock', np.array([-1, 1]), rows)])
    bag.write_block([])
    bag.write_block([('/clock', np.array([0, 1]), rows)])
    assert bag.counts == {'/clock': 2}
    bag.close()
    with pytest.raises(BagError, match='closed'):
        bag.write_block([('/clock', np.array([0, 1]), rows)])


def test_one_block_over_several_chunks(tmp_path: Path) -> None:
    # 6000 periods in one block (about 4 MB: several chunks closed inside it), then a block
    # of one topic alone (one group, no merge) over a chunk boundary.
    big = period_blocks(0, 6000)
    clocks = [(NAMES['clock'], np.arange(90_000) + 7, cv.clock_cdr_rows(np.arange(90_000)))]
    paths = {mode: tmp_path / mode / 'bag' for mode in ('single', 'block')}
    with open_bag(paths['single']) as single, open_bag(paths['block']) as block:
        for topic, ns, data in merged(big):
            single.write_raw(topic, ns, data)
        for (topic, t_ns, rows) in clocks:
            for ns, row in zip(t_ns.tolist(), rows, strict=True):
                single.write_raw(topic, ns, row.tobytes())
        block.write_block(blocks_in_ns(big))
        block.write_block(clocks)
    assert bag_files(paths['block']) == bag_files(paths['single'])
    from mcap.reader import make_reader

    with (paths['block'] / 'bag.mcap').open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    assert len(summary.chunk_indexes) >= 5


@st.composite
def blocks(draw: st.DrawFn) -> list[list[tuple[str, np.ndarray, np.ndarray]]]:
    """Blocks of entries on three topics: shared, tied, unsorted times, empty entries."""
    out = []
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        entries: list[tuple[str, np.ndarray, np.ndarray]] = []
        for _ in range(draw(st.integers(min_value=1, max_value=5))):
            topic = draw(st.sampled_from(['/a', '/b', '/c']))
            if entries and draw(st.booleans()):
                times = entries[-1][1]  # the same array: a group when strictly increasing
            elif draw(st.booleans()):
                times = np.cumsum(draw(hnp.arrays(np.int64, draw(st.integers(0, 40)),
                                                  elements=st.integers(1, 3))))
            else:
                times = draw(hnp.arrays(np.int64, draw(st.integers(0, 40)),
                                        elements=st.integers(0, 30)))
            width = draw(st.integers(min_value=1, max_value=300))
            rows = draw(hnp.arrays(np.uint8, (times.shape[0], width)))
            entries.append((topic, times, rows))
        out.append(entries)
    return out


def merged_ns(entries: list[tuple[str, np.ndarray, np.ndarray]]) -> list[tuple[str, int, bytes]]:
    out = [(int(t), i, j, topic, rows[j].tobytes())
           for i, (topic, times, rows) in enumerate(entries) for j, t in enumerate(times)]
    out.sort(key=lambda m: m[:3])
    return [(topic, ns, data) for ns, _, _, topic, data in out]


@given(block_list=blocks(), singles=st.lists(st.integers(0, 30), max_size=3))
@settings(max_examples=30)
def test_random_blocks_with_small_chunks(block_list: list[list[tuple[str, np.ndarray,
                                                                     np.ndarray]]],
                                         singles: list[int]) -> None:
    # With chunks of a few kB every block closes chunks at arbitrary records; the block
    # path must write the bytes of the appender's message-by-message path.
    import flexbeam_msgs_py.bag as bag_module

    with tempfile.TemporaryDirectory() as tmp, \
            pytest.MonkeyPatch.context() as patch:
        patch.setattr(bag_module, '_MCAP_CHUNK_BYTES', 3000)
        paths = {mode: Path(tmp) / mode / 'bag' for mode in ('single', 'block')}
        bags = {mode: BagWriter(path) for mode, path in paths.items()}
        for bag in bags.values():
            for topic in ('/a', '/b', '/c'):
                bag.add_topic(topic, 'std_msgs/msg/String')
        for entries in block_list:
            for topic, ns, data in merged_ns(entries):
                bags['single'].write_raw(topic, ns, data)
            bags['block'].write_block(entries)
            for ns in singles:
                for bag in bags.values():
                    bag.write_raw('/b', ns, b'\x00\x01\x00\x00' + bytes(ns))
        assert bags['block'].counts == bags['single'].counts
        for bag in bags.values():
            bag.close()
        assert bag_files(paths['block']) == bag_files(paths['single'])


@pytest.mark.parametrize('direct', [True, False])
def test_close_from_a_signal_handler_during_a_block(tmp_path: Path, direct: bool) -> None:
    # As for write_raw: the close waits for the end of the block, which is then in the bag.
    import signal

    bag = BagWriter(tmp_path / 'sig', direct=direct)
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    previous = signal.signal(signal.SIGUSR1, lambda *_: bag.close())
    try:
        target = bag._appender if direct else bag
        name = 'write_block' if direct else '_write_one_by_one'
        original = getattr(target, name)

        def write_and_signal(*args: object) -> None:
            signal.raise_signal(signal.SIGUSR1)
            original(*args)

        setattr(target, name, write_and_signal)
        bag.write_block([('/clock', np.arange(5), cv.clock_cdr_rows(np.arange(5) * 1e-9))])
    finally:
        signal.signal(signal.SIGUSR1, previous)
    assert bag.closed
    with BagReader(tmp_path / 'sig') as reader:
        assert reader.message_counts == {'/clock': 5}


def test_refilled_input_arrays_do_not_change_what_was_written(tmp_path: Path) -> None:
    # A caller may refill its times and rows buffers for the next block.
    t_ns, rows = np.empty(50, dtype=np.int64), np.empty((50, 12), dtype=np.uint8)
    paths = {mode: tmp_path / mode / 'bag' for mode in ('single', 'block')}
    with BagWriter(paths['single']) as single, BagWriter(paths['block']) as block:
        for bag in (single, block):
            bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for first in range(0, 1000, 50):
            t_ns[:] = np.arange(first, first + 50) * 1_000_000
            rows[:] = cv.clock_cdr_rows(t_ns / 1e9)
            block.write_block([('/clock', t_ns, rows)])
            for ns, row in zip(t_ns.tolist(), rows, strict=True):
                single.write_raw('/clock', ns, row.tobytes())
    assert bag_files(paths['block']) == bag_files(paths['single'])

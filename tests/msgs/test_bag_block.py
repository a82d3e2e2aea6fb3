"""``BagWriter.write_block``: the bag of writing the same messages one by one, byte for byte."""

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.bag import cdr_rows
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.bag.writer import BagWriter
from flexbeam_msgs_py.errors import BagError
from flexbeam_msgs_py.messages import serialize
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
        (NAMES['joint_states'], t, cdr_rows.joint_state_rows(t, JOINTS, theta, theta, theta)),
        (NAMES['flexbeam/estimate/joint_states'], t,
         cdr_rows.joint_state_rows(t, JOINTS, theta, theta)),
        (NAMES['effort_controller/commands'], t, cdr_rows.effort_command_rows(theta)),
        (NAMES['clock'], t, cdr_rows.clock_rows(t)),
        (NAMES['flexbeam/truth/beam'], tf, cdr_rows.beam_cloud_rows(tf, r, u, -u)),
        (NAMES['flexbeam/truth/tip'], tf, cdr_rows.tip_rows(tf, 1.0, tip)),
        (NAMES['flexbeam/truth/root_wrench'], tf, cdr_rows.root_wrench_rows(tf, moment, shear)),
        (NAMES['flexbeam/estimate/beam'], tf, cdr_rows.beam_cloud_rows(tf, r, u, u)),
        (NAMES['flexbeam/estimate/tip'], tf, cdr_rows.tip_rows(tf, 1.0, tip)),
        (NAMES['flexbeam/estimate/root_wrench'], tf, cdr_rows.root_wrench_rows(tf, shear, moment)),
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


@pytest.mark.parametrize('options', [{}, {'compress': False}, {'storage': 'sqlite3'}],
                         ids=['zstd', 'plain', 'sqlite3'])
def test_blocks_write_the_bag_of_single_writes(tmp_path: Path, options: dict[str, Any]) -> None:
    # 2000 periods of 100: about 2.6 MB, so chunks close inside blocks (and between them); a
    # few single writes in between, and a block with out-of-order and tied times.
    blocks = [period_blocks(first, 100) for first in range(0, 2000, 100)]
    odd = [(NAMES['clock'], np.array([5.0, 1.0, 1.0, 3.0]), cdr_rows.clock_rows([5.0, 1, 1, 3])),
           (NAMES['effort_controller/commands'], np.array([1.0, 0.5]),
            cdr_rows.effort_command_rows(np.eye(2, 3)))]
    single_path, block_path = tmp_path / 'single' / 'bag', tmp_path / 'block' / 'bag'
    with open_bag(single_path, **options) as single, open_bag(block_path, **options) as block:
        for index, entries in enumerate([*blocks, odd]):
            for topic, ns, data in merged(entries):
                single.write_raw(topic, ns, data)
            block.write_block(blocks_in_ns(entries))
            if index % 7 == 3:
                data = serialize(cv.clock_msg(0.25), 'rosgraph_msgs/msg/Clock')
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
    rows = cdr_rows.clock_rows([0.0, 1.0])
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


def test_refilled_input_arrays_do_not_change_what_was_written(tmp_path: Path) -> None:
    # A caller may refill its times and rows buffers for the next block.
    t_ns, rows = np.empty(50, dtype=np.int64), np.empty((50, 12), dtype=np.uint8)
    paths = {mode: tmp_path / mode / 'bag' for mode in ('single', 'block')}
    with BagWriter(paths['single']) as single, BagWriter(paths['block']) as block:
        for bag in (single, block):
            bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for first in range(0, 1000, 50):
            t_ns[:] = np.arange(first, first + 50) * 1_000_000
            rows[:] = cdr_rows.clock_rows(t_ns / 1e9)
            block.write_block([('/clock', t_ns, rows)])
            for ns, row in zip(t_ns.tolist(), rows, strict=True):
                single.write_raw('/clock', ns, row.tobytes())
    assert bag_files(paths['block']) == bag_files(paths['single'])

"""Bag recovery after a killed recording: every complete chunk comes back (bag_repair)."""

from pathlib import Path
import shutil
import signal
import subprocess
import sys
import textwrap

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
import numpy as np
import pytest
import yaml

from flexbeam_msgs_py.bag.reader import BagReader, read_custom_data
from flexbeam_msgs_py.bag.repair import needs_repair, register, repair_bag
from flexbeam_msgs_py.bag.writer import CUSTOM_DATA_FILE, BagWriter
from flexbeam_msgs_py.conversions import joint_state_arrays, joint_state_msg
from flexbeam_msgs_py.errors import BagError

JOINTS = ('joint1', 'joint2', 'joint3')
TOPIC = '/joint_states'
ROOT = Path(__file__).resolve().parents[2]


PARAMETERS = '/**:\n  ros__parameters:\n    beam:\n      modes: 4\n'


def write_bag(path: Path, n: int) -> None:
    """A bag of n JointStates; message i carries i in effort[0] and is stamped i ms."""
    with BagWriter(path) as bag:
        bag.add_topic(TOPIC, 'sensor_msgs/msg/JointState')
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        bag.set_custom_data('flexbeam.parameters', PARAMETERS)
        rng = np.random.default_rng(0)
        for i in range(n):
            msg = joint_state_msg(
                i * 1e-3, JOINTS, rng.standard_normal(3), np.zeros(3), [float(i), 0.0, 0.0]
            )
            bag.write(TOPIC, i * 1_000_000, msg)


def chunk_ends(mcap: Path) -> list[tuple[int, int]]:
    """(end offset, messages) of every chunk of a complete file, from its chunk index."""
    with mcap.open('rb') as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        ends = []
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(index.chunk_start_offset)
            chunk = next(iter(StreamReader(f, skip_magic=True, emit_chunks=True).records))
            assert isinstance(chunk, Chunk)
            count = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            ends.append((index.chunk_start_offset + index.chunk_length, count))
    return ends


def recovered_sequence(bag: Path) -> list[int]:
    with BagReader(bag) as reader:
        return [
            int(joint_state_arrays(msg, JOINTS).effort[0])
            for _, _, msg in reader.messages([TOPIC])
        ]


@pytest.fixture(scope='module')
def complete_bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('bags') / 'complete'
    write_bag(path, 12_000)  # two full chunks of 1 MiB (uncompressed) and a part
    return path


@pytest.fixture(scope='module')
def complete_chunks(complete_bag) -> list[tuple[int, int]]:
    return chunk_ends(complete_bag / 'complete.mcap')


def truncated_copy(complete: Path, where: Path, cut: int) -> Path:
    bag = where / 'killed'
    bag.mkdir()
    data = (complete / 'complete.mcap').read_bytes()[:cut]
    (bag / 'killed.mcap').write_bytes(data)
    # What the killed writer leaves beside it: custom_data, written when it was set.
    (bag / CUSTOM_DATA_FILE).write_text(yaml.safe_dump({'flexbeam.parameters': PARAMETERS}))
    return bag


@settings(max_examples=10)
@given(fraction=st.floats(0.0, 1.0))
def test_every_complete_chunk_is_recovered_wherever_the_file_stops(
    complete_bag, tmp_path_factory, fraction
):
    size = (complete_bag / 'complete.mcap').stat().st_size
    cut = int(fraction * size)
    bag = truncated_copy(complete_bag, tmp_path_factory.mktemp('cut'), cut)
    assert needs_repair(bag)
    complete = sum(
        count for end, count in chunk_ends(complete_bag / 'complete.mcap') if end <= cut
    )
    if complete == 0:
        with pytest.raises(BagError, match='no complete chunk'):
            repair_bag(bag)
        return
    report = repair_bag(bag)
    assert report.messages == complete
    assert recovered_sequence(bag) == list(range(complete))
    assert not needs_repair(bag)
    assert (bag / 'killed.mcap.damaged').is_file()
    # The parameters come back from the side file; the repaired bag needs it no more.
    assert read_custom_data(bag) == report.custom_data == {'flexbeam.parameters': PARAMETERS}
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy'
    assert not (bag / CUSTOM_DATA_FILE).exists()


def test_the_repaired_bag_keeps_types_hashes_qos_and_compression(complete_bag, tmp_path):
    size = (complete_bag / 'complete.mcap').stat().st_size
    bag = truncated_copy(complete_bag, tmp_path, size - 100)  # only the summary is lost
    out = tmp_path / 'repaired'
    report = repair_bag(bag, out)
    assert report.messages == 12_000
    assert (bag / 'killed.mcap').is_file()  # --output leaves the damaged bag alone
    with BagReader(complete_bag) as original, BagReader(out) as repaired:
        assert repaired.topics == {TOPIC: 'sensor_msgs/msg/JointState'}  # /clock had none
        assert repaired.type_hashes[TOPIC] == original.type_hashes[TOPIC]
        assert repaired.qos(TOPIC) == original.qos(TOPIC)
        pairs = zip(original.raw_messages([TOPIC]), repaired.raw_messages([TOPIC]), strict=True)
        assert all(a == b for a, b in pairs)  # payloads and times byte for byte
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['custom_data'] == {'flexbeam.parameters': PARAMETERS}
    with (out / 'repaired.mcap').open('rb') as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks
    assert {chunk.compression for chunk in chunks} == {'zstd'}


def test_output_is_staged_at_the_output_not_beside_the_source(complete_bag, tmp_path,
                                                              monkeypatch):
    # The source's disk is full (ENOSPC after a disk-full stop): nothing may be created there.
    size = (complete_bag / 'complete.mcap').stat().st_size
    source_disk, other_disk = tmp_path / 'full', tmp_path / 'other'
    source_disk.mkdir()
    bag = truncated_copy(complete_bag, source_disk, size // 2)
    made = []
    real_mkdir = Path.mkdir

    def mkdir(self: Path, *args, **kwargs) -> None:
        if source_disk in self.parents or self == source_disk:
            raise OSError(28, 'No space left on device', str(self))
        made.append(self)
        real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, 'mkdir', mkdir)
    report = repair_bag(bag, other_disk / 'repaired')
    monkeypatch.undo()
    assert report.messages > 0
    assert any(other_disk in path.parents for path in made)
    assert sorted(p.name for p in source_disk.iterdir()) == ['killed']
    assert recovered_sequence(other_disk / 'repaired') == list(range(report.messages))
    assert not any(p.name.startswith('.') for p in other_disk.iterdir())  # staging removed


def test_a_closed_bag_needs_no_repair_and_bad_input_is_a_clear_error(complete_bag, tmp_path):
    assert not needs_repair(complete_bag)
    with pytest.raises(BagError, match='not a bag directory'):
        repair_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=r'expected one \.mcap file'):
        repair_bag(tmp_path / 'empty')
    with pytest.raises(BagError, match='exists already'):
        repair_bag(complete_bag, tmp_path / 'empty')


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from flexbeam_msgs_py.bag.writer import BagWriter
    from flexbeam_msgs_py.conversions import joint_state_msg
    with BagWriter(sys.argv[1]) as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for i in range(10**7):
            msg = joint_state_msg(i * 1e-3, ('joint1', 'joint2', 'joint3'), np.zeros(3),
                                  np.zeros(3), [float(i), 0.0, 0.0])
            bag.write('/joint_states', i * 1_000_000, msg)
            if i % 500 == 499:
                print(i + 1, flush=True)  # messages handed to the writer so far
""")


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_sigkill_at_a_random_moment_loses_at_most_the_last_chunk(tmp_path, seed):
    rng = np.random.default_rng(seed)
    bag = tmp_path / 'run'
    env = {
        'PYTHONPATH': ':'.join(str(ROOT / 'src' / pkg) for pkg in ('flexbeam_msgs_py',)),
        'PATH': '/usr/bin:/bin',
        'OMP_NUM_THREADS': '1',
        'OPENBLAS_NUM_THREADS': '1',
    }
    child = subprocess.Popen(
        [sys.executable, '-c', CHILD, str(bag)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert child.stdout is not None
    stop_after = int(rng.integers(2, 40))  # between 1 000 and 20 000 messages
    written = 0
    for _ in range(stop_after):
        written = int(child.stdout.readline())
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert child.returncode == -signal.SIGKILL
    assert needs_repair(bag)
    # A chunk closes when it holds more than 1 MiB of message records.
    record = 31 + len(joint_state_msg_bytes())
    per_chunk = 2**20 // record + 1
    if written < per_chunk:
        with pytest.raises(BagError):
            repair_bag(bag)
        return
    report = repair_bag(bag)
    sequence = recovered_sequence(bag)
    assert sequence == list(range(len(sequence)))  # a prefix, in order, nothing corrupt
    assert report.messages == len(sequence)
    # Whole chunks only (the first also holds the schema and channel records).
    assert report.chunks * per_chunk - 10 <= len(sequence) <= report.chunks * per_chunk
    assert len(sequence) >= written - per_chunk  # at most the last chunk lost


def joint_state_msg_bytes() -> bytes:
    from flexbeam_msgs_py.messages import serialize

    msg = joint_state_msg(0.0, JOINTS, np.zeros(3), np.zeros(3), [1.0, 0.0, 0.0])
    return bytes(serialize(msg, 'sensor_msgs/msg/JointState'))


def test_flexbeam_bag_repair_command(complete_bag, tmp_path, capsys):
    import argparse

    parser = argparse.ArgumentParser(prog='flexbeam')
    register(parser.add_subparsers(dest='command'))
    size = (complete_bag / 'complete.mcap').stat().st_size
    bag = truncated_copy(complete_bag, tmp_path, size // 2)
    args = parser.parse_args(['bag', 'repair', str(bag)])
    assert args.func(args) == 0
    assert 'recovered' in capsys.readouterr().out
    args = parser.parse_args(['bag', 'repair', str(bag)])
    assert args.func(args) == 0
    assert 'nothing to repair' in capsys.readouterr().out
    shutil.rmtree(bag)

"""`flexbeam sil` killed by SIGKILL at a random moment: its bag is recovered up to the last chunk.

The run records wide beam fields at the full rate (1000 points per cloud, sim.field_rate_hz =
sim.rate_hz) so that a chunk (1 MiB) fills every dozen steps and a kill after a few seconds
leaves many of them on disk.
"""

from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

from flexbeam_msgs_py.bag.reader import BagReader, read_custom_data
from flexbeam_msgs_py.bag.repair import needs_repair, repair_bag
from flexbeam_msgs_py.params.schema import parse_params_text

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = (
    'flexbeam_msgs_py',
    'flexbeam_sim',
    'flexbeam_observer',
    'flexbeam_controller',
    'flexbeam_bringup',
)
FULL_RATE = (
    '/clock',
    '/joint_states',
    '/effort_controller/commands',
    '/flexbeam/truth/beam',
    '/flexbeam/truth/tip',
)
CHUNK_BYTES = 2**20
"""rosbags closes a chunk once it holds more than this many (uncompressed) bytes."""


def start_sil(bag: Path) -> subprocess.Popen[bytes]:
    env = {
        'PYTHONPATH': ':'.join(str(ROOT / 'src' / p) for p in PACKAGES),
        'PATH': '/usr/bin:/bin',
        'OMP_NUM_THREADS': '1',
        'OPENBLAS_NUM_THREADS': '1',
    }
    command = [
        sys.executable,
        '-m',
        'flexbeam_bringup.cli',
        'sil',
        '--no-progress',
        '--duration',
        '60',
        '--bag',
        str(bag),
        '-p',
        'beam.modes:=2',
        '-p',
        'beam.sample_points:=1000',
        '-p',
        'sim.field_rate_hz:=1000.0',
    ]
    return subprocess.Popen(
        command, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


@pytest.mark.parametrize('seed', [0, 1])
def test_sil_killed_at_a_random_moment_is_recovered_up_to_the_last_chunk(tmp_path, seed):
    bag = tmp_path / 'killed'
    child = start_sil(bag)
    mcap = bag / 'killed.mcap'
    deadline = time.monotonic() + 120
    while not (mcap.is_file() and mcap.stat().st_size > 0):  # first chunk on disk
        assert child.poll() is None, 'flexbeam sil ended before writing a chunk'
        assert time.monotonic() < deadline, 'no chunk within 120 s'
        time.sleep(0.05)
    time.sleep(np.random.default_rng(seed).uniform(0.0, 3.0))
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert child.returncode == -signal.SIGKILL
    assert needs_repair(bag)

    report = repair_bag(bag)
    # What was on disk but not recovered is less than one chunk: a chunk cut off mid-write.
    assert report.file_size - report.stopped_at < CHUNK_BYTES + 2**16
    assert report.chunks >= 1
    # The run's parameters come back (written at open), so flexbeam eval evaluates this run.
    stored = parse_params_text(read_custom_data(bag)['flexbeam.parameters'], source='bag')
    assert stored['beam.modes'] == 2
    assert stored['beam.sample_points'] == 1000
    assert stored['sim.field_rate_hz'] == 1000.0

    h_ns = 1_000_000
    with BagReader(bag) as reader:
        stamps: dict[str, list[int]] = {topic: [] for topic in reader.topics}
        for topic, t_ns, _ in reader.messages():
            stamps[topic].append(t_ns)
    counts = {topic: len(stamps[topic]) for topic in FULL_RATE}
    for topic in FULL_RATE:
        # A contiguous prefix of the run: every period from t = 0, none missing or repeated.
        np.testing.assert_array_equal(stamps[topic], np.arange(counts[topic]) * h_ns)
    # All topics stop at the same chunk boundary (each step writes every topic in one chunk
    # or the next), so they differ by at most one step.
    assert max(counts.values()) - min(counts.values()) <= 1
    assert sum(len(s) for s in stamps.values()) == report.messages

    # An independent decoder reads every recovered message.
    with (bag / 'killed.mcap').open('rb') as f:
        decoded = sum(
            1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        )
    assert decoded == report.messages

"""Packing and writing one 1 ms period's messages: per message vs in blocks of periods (issue 7).

Run: ``python benchmarks/recording.py [--periods N] [--block K] [--repeat R]`` (PYTHONPATH as
in the README). CPU time of this process (``time.process_time``), one BLAS thread, on the
messages of the default ``flexbeam sil`` recording: per 1 kHz period a JointState, the
estimated JointState, the effort command and the clock; every 10th period the truth and
estimate beam clouds (21 points), tips and root wrenches (4.6 messages per period). The values
are stand-ins (random); the layouts and sizes are the runner's.

1. Per message: ``conversions.*_cdr`` + ``Recorder.write_cdr`` (the per-period runner).
2. In blocks: ``conversions.*_cdr_rows`` + ``Recorder.write_block`` per block of K periods.
   Both write a zstd-compressed bag (the Recorder's); the two bags are checked byte-identical.
3. zstd: the CPU time of rosbags' chunk compressor inside the block path (its share of the
   write), and what level 1 / no compression would cost (a proposal only: the bag's
   compression is a user-visible setting).

Each figure is the best of ``--repeat`` runs (the machine is shared: the minimum is the least
disturbed).
"""

from __future__ import annotations

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from collections.abc import Callable
from pathlib import Path
import tempfile
import time
from typing import Any

import numpy as np

from flexbeam_bringup.recording import Recorder
from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py import topics

JOINTS = topics.JOINT_NAMES
POINTS = np.linspace(0.0, 1.0, 21)
STRIDE = 10
PARAMETERS = '/**:\n  ros__parameters: {}\n'


def signals(periods: int) -> dict[str, np.ndarray]:
    """Stand-in loop signals for ``periods`` 1 kHz periods."""
    rng = np.random.default_rng(0)
    k = np.arange(periods)
    field = k % STRIDE == 0
    m = int(field.sum())
    return {'t': k / 1000.0, 'theta': rng.normal(size=(periods, 3)),
            'dtheta': rng.normal(size=(periods, 3)), 'tau': rng.normal(size=(periods, 3)),
            'hat': rng.normal(size=(periods, 3)), 'dhat': rng.normal(size=(periods, 3)),
            'command': rng.normal(size=(periods, 3)), 'field': field,
            'u': 1e-3 * rng.normal(size=(m, POINTS.size)),
            'u_dot': 1e-2 * rng.normal(size=(m, POINTS.size)),
            'loads': rng.normal(size=(m, 6))}


def pack_per_message(s: dict[str, np.ndarray]) -> list[tuple[topics.Topic, float, bytes]]:
    """Pack the runner's messages one by one, in its per-period order."""
    out = []
    j = 0
    for k, t in enumerate(s['t'].tolist()):
        out.append((topics.JOINT_STATES, t, cv.joint_state_cdr(
            t, JOINTS, s['theta'][k], s['dtheta'][k], s['tau'][k])))
        out.append((topics.ESTIMATE_JOINT_STATES, t, cv.joint_state_cdr(
            t, JOINTS, s['hat'][k], s['dhat'][k])))
        out.append((topics.EFFORT_COMMAND, t, cv.effort_command_cdr(s['command'][k])))
        out.append((topics.CLOCK_TOPIC, t, cv.clock_cdr(t)))
        if s['field'][k]:
            u, u_dot, loads = s['u'][j], s['u_dot'][j], s['loads'][j]
            out.append((topics.TRUTH_BEAM, t, cv.beam_cloud_cdr(t, POINTS, u, u_dot)))
            out.append((topics.TRUTH_TIP, t, cv.tip_cdr(t, 1.0, loads[0])))
            out.append((topics.TRUTH_ROOT_WRENCH, t, cv.root_wrench_cdr(t, loads[1], loads[2])))
            out.append((topics.ESTIMATE_BEAM, t, cv.beam_cloud_cdr(t, POINTS, u, u_dot)))
            out.append((topics.ESTIMATE_TIP, t, cv.tip_cdr(t, 1.0, loads[3])))
            out.append((topics.ESTIMATE_ROOT_WRENCH, t,
                        cv.root_wrench_cdr(t, loads[4], loads[5])))
            j += 1
    return out


Block = list[tuple[topics.Topic, np.ndarray, np.ndarray]]


def pack_blocks(s: dict[str, np.ndarray], block: int) -> list[Block]:
    """Pack the same messages K periods at a time, entries in the runner's order."""
    out = []
    field_index = np.cumsum(s['field']) - 1
    for first in range(0, s['t'].size, block):
        sl = slice(first, first + block)
        t, field = s['t'][sl], s['field'][sl]
        rows = field_index[sl][field]
        tf, u, u_dot, loads = t[field], s['u'][rows], s['u_dot'][rows], s['loads'][rows]
        out.append([
            (topics.JOINT_STATES, t, cv.joint_state_cdr_rows(
                t, JOINTS, s['theta'][sl], s['dtheta'][sl], s['tau'][sl])),
            (topics.ESTIMATE_JOINT_STATES, t, cv.joint_state_cdr_rows(
                t, JOINTS, s['hat'][sl], s['dhat'][sl])),
            (topics.EFFORT_COMMAND, t, cv.effort_command_cdr_rows(s['command'][sl])),
            (topics.CLOCK_TOPIC, t, cv.clock_cdr_rows(t)),
            (topics.TRUTH_BEAM, tf, cv.beam_cloud_cdr_rows(tf, POINTS, u, u_dot)),
            (topics.TRUTH_TIP, tf, cv.tip_cdr_rows(tf, 1.0, loads[:, 0])),
            (topics.TRUTH_ROOT_WRENCH, tf, cv.root_wrench_cdr_rows(tf, loads[:, 1],
                                                                   loads[:, 2])),
            (topics.ESTIMATE_BEAM, tf, cv.beam_cloud_cdr_rows(tf, POINTS, u, u_dot)),
            (topics.ESTIMATE_TIP, tf, cv.tip_cdr_rows(tf, 1.0, loads[:, 3])),
            (topics.ESTIMATE_ROOT_WRENCH, tf, cv.root_wrench_cdr_rows(tf, loads[:, 4],
                                                                      loads[:, 5])),
        ])
    return out


def cpu(function: Callable[[], Any]) -> tuple[float, Any]:
    start = time.process_time()
    result = function()
    return time.process_time() - start, result


class CompressorClock:
    """Wraps a bag's chunk compressor: CPU time and bytes in/out (optionally another level)."""

    def __init__(self, recorder: Recorder, level: int | None = None) -> None:
        storage = recorder.bag._writer.storage  # type: ignore[union-attr]
        self.compress = storage.compressor
        self.level = level
        self.seconds = self.during_writes = 0.0
        self.bytes_in = self.bytes_out = 0
        storage.compressor = self

    def __call__(self, data: bytes) -> bytes:
        """Compress ``data`` as the bag's compressor does, timed."""
        start = time.process_time()
        out: bytes = (self.compress(data) if self.level is None
                      else self.compress(data, level=self.level))
        self.seconds += time.process_time() - start
        self.bytes_in += len(data)
        self.bytes_out += len(out)
        return out


def record(path: Path, write: Callable[[Recorder], None], compress: bool = True,
           level: int | None = None) -> tuple[float, float, CompressorClock | None]:
    """CPU time of ``write`` and of the close on a fresh Recorder (its compression)."""
    recorder = Recorder(path, overwrite=True, joints=JOINTS, parameters_yaml=PARAMETERS)
    if not compress:
        recorder.bag.close()
        recorder.bag = type(recorder.bag)(path, overwrite=True, compress=False)
        for topic in topics.TOPICS:
            recorder.bag.add_topic(topics.absolute(topic.name), topic.type, topic.qos)
    clock = CompressorClock(recorder, level) if compress else None
    seconds, _ = cpu(lambda: write(recorder))
    if clock is not None:
        clock.during_writes = clock.seconds
    # The close compresses the last chunk and writes the summary and metadata.yaml: a cost
    # per bag, not per period.
    closing, _ = cpu(recorder.close)
    return seconds, closing, clock


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--periods', type=int, default=10_000, help='1 ms periods (10 s)')
    parser.add_argument('--block', type=int, default=100, help='periods per block')
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    s = signals(args.periods)
    n = args.periods
    best: dict[str, float] = {}

    def keep(name: str, seconds: float) -> None:
        best[name] = min(best.get(name, np.inf), seconds / n * 1e6)

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for _ in range(args.repeat):
            seconds, messages = cpu(lambda: pack_per_message(s))
            keep('pack_single', seconds)
            seconds, blocks = cpu(lambda: pack_blocks(s, args.block))
            keep('pack_block', seconds)

            def single(recorder: Recorder, messages: Any = messages) -> None:
                for topic, t, data in messages:
                    recorder.write_cdr(topic, t, data)

            def bulk(recorder: Recorder, blocks: Any = blocks) -> None:
                for entries in blocks:
                    recorder.write_block(entries)

            seconds, closing, _ = record(root / 'single' / 'bag', single)
            keep('write_single', seconds)
            keep('close_single', closing * n)
            seconds, closing, clock = record(root / 'block' / 'bag', bulk)
            keep('write_block', seconds)
            keep('close_block', closing * n)
            assert clock is not None
            keep('zstd_block', clock.during_writes)
            seconds, _, clock1 = record(root / 'level1' / 'bag', bulk, level=1)
            keep('write_block_level1', seconds)
            seconds, _, _ = record(root / 'plain' / 'bag', bulk, compress=False)
            keep('write_block_plain', seconds)
            files = [{p.name: p.read_bytes() for p in sorted((root / m / 'bag').iterdir())}
                     for m in ('single', 'block')]
            if files[0] != files[1]:
                raise SystemExit('the block bag differs from the per-message bag')
        ratio_in = clock.bytes_in / clock.bytes_out
        bytes_per_period = clock.bytes_in / n
        ratio_1 = clock1.bytes_in / clock1.bytes_out if clock1 else float('nan')

    per_message = best['pack_single'] + best['write_single']
    per_block = best['pack_block'] + best['write_block']
    print(f'{n} periods of 1 ms, {len(messages) / n:.1f} messages per period, blocks of '
          f"{args.block} periods, zstd chunks (the Recorder's); µs of CPU per period, best "
          f'of {args.repeat}:')
    print(f'  per message : pack {best["pack_single"]:6.2f} + write {best["write_single"]:6.2f}'
          f' = {per_message:6.2f}')
    print(f'  in blocks   : pack {best["pack_block"]:6.2f} + write {best["write_block"]:6.2f}'
          f' = {per_block:6.2f}   (ratio {per_message / per_block:.1f}x; bags byte-identical)')
    print(f'  of the block write, zstd (default level 3) of the chunks: '
          f'{best["zstd_block"]:.2f} µs ({best["zstd_block"] / best["write_block"]:.0%}); '
          f'{bytes_per_period:.0f} bytes per period before compression, ratio {ratio_in:.2f}')
    print(f'  block write with zstd level 1: {best["write_block_level1"]:.2f} µs (ratio '
          f'{ratio_1:.2f}); uncompressed: {best["write_block_plain"]:.2f} µs')
    print(f'  closing the bag (last chunk, summary, metadata.yaml): '
          f'{best["close_single"] / 1e3:.0f} / {best["close_block"] / 1e3:.0f} ms per bag '
          '(per message / blocks; not in the per-period figures)')


if __name__ == '__main__':
    main()

"""Recording of ``flexbeam sil``: typed messages vs the numpy rows of `bag.cdr_rows` (issue 16).

Run: ``python benchmarks/recording.py [--periods N] [--block K] [--repeat R] [--runs N]``
(PYTHONPATH as in the README). On the messages of the default recording (per 1 kHz period a
JointState, the estimated JointState, the effort command and the clock; every 10th period the
truth and estimate beam clouds (21 points), tips and root wrenches: 4.6 messages per period;
stand-in values, the runner's layouts):

1. pack, CPU µs per period (``time.process_time``, one BLAS thread): each message built by
   `flexbeam_msgs_py.conversions` (rosbags' classes) and serialised by rosbags' typestore,
   vs the rows of `flexbeam_msgs_py.bag.cdr_rows` per block of K periods (bytes checked equal);
2. write: the rows through rosbags' public ``Writer.write``, one call per message
   (`BagWriter.write_block`, zstd chunks), CPU µs per period;
3. the whole loop: ``flexbeam sil`` (10 s paper run) as a subprocess, its summary's real-time
   factor with the rows (as shipped), with typed serialisation instead (the rows functions
   replaced by build + serialise per message), and without a bag. Best of ``--runs`` (the
   machine is shared: the best is the least disturbed).
"""

from __future__ import annotations

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from collections.abc import Callable
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from flexbeam_bringup.recording import Recorder
from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py import topics
from flexbeam_msgs_py.bag import cdr_rows
from flexbeam_msgs_py.messages import rosbags_class, serialize

JOINTS = topics.JOINT_NAMES
POINTS = np.linspace(0.0, 1.0, 21)
STRIDE = 10
PARAMETERS = '/**:\n  ros__parameters: {}\n'

#: The rows functions of `cdr_rows` done the typed way: one message built and serialised by
#: rosbags per sample (what the recorder would cost without the rows codec).
TYPED_ROWS = """
import numpy as np
from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.bag import cdr_rows
from flexbeam_msgs_py.messages import rosbags_class as R, serialize

def stack(items):
    return np.array([np.frombuffer(b, dtype=np.uint8) for b in items])

def js(t, joints, p, v=None, e=None, frame_id='base_link'):
    return stack([serialize(cv.joint_state_msg(t[k], joints, p[k], None if v is None else v[k],
                  None if e is None else e[k], frame_id, R), 'sensor_msgs/msg/JointState')
                  for k in range(len(t))])

cdr_rows.joint_state_rows = js
cdr_rows.effort_command_rows = lambda tau: stack([serialize(cv.effort_command_msg(x, R),
    'std_msgs/msg/Float64MultiArray') for x in tau])
cdr_rows.clock_rows = lambda t: stack([serialize(cv.clock_msg(x, R), 'rosgraph_msgs/msg/Clock')
    for x in t])
cdr_rows.beam_cloud_rows = lambda t, r, u, ud: stack([serialize(cv.beam_cloud_msg(
    t[k], r, u[k], ud[k], classes=R), 'sensor_msgs/msg/PointCloud2') for k in range(len(t))])
cdr_rows.tip_rows = lambda t, l, d: stack([serialize(cv.tip_msg(t[k], l, d[k], classes=R),
    'geometry_msgs/msg/PointStamped') for k in range(len(t))])
cdr_rows.root_wrench_rows = lambda t, m, s: stack([serialize(cv.root_wrench_msg(
    t[k], m[k], s[k], classes=R), 'geometry_msgs/msg/WrenchStamped') for k in range(len(t))])
"""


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


Block = list[tuple[topics.Topic, np.ndarray, np.ndarray]]


def pack_typed(s: dict[str, np.ndarray]) -> dict[str, list[bytes]]:
    """Each message built (rosbags' classes) and serialised by rosbags, per topic."""
    out: dict[str, list[bytes]] = {}

    def add(topic: topics.Topic, msg: Any) -> None:
        out.setdefault(topic.name, []).append(serialize(msg, topic.type))

    j = 0
    for k, t in enumerate(s['t'].tolist()):
        add(topics.JOINT_STATES, cv.joint_state_msg(t, JOINTS, s['theta'][k], s['dtheta'][k],
                                                    s['tau'][k], classes=rosbags_class))
        add(topics.ESTIMATE_JOINT_STATES, cv.joint_state_msg(t, JOINTS, s['hat'][k],
                                                             s['dhat'][k], classes=rosbags_class))
        add(topics.EFFORT_COMMAND, cv.effort_command_msg(s['command'][k], rosbags_class))
        add(topics.CLOCK_TOPIC, cv.clock_msg(t, rosbags_class))
        if s['field'][k]:
            u, u_dot, loads = s['u'][j], s['u_dot'][j], s['loads'][j]
            for beam, tip, wrench, (a, b, c) in (
                    (topics.TRUTH_BEAM, topics.TRUTH_TIP, topics.TRUTH_ROOT_WRENCH, loads[:3]),
                    (topics.ESTIMATE_BEAM, topics.ESTIMATE_TIP, topics.ESTIMATE_ROOT_WRENCH,
                     loads[3:])):
                add(beam, cv.beam_cloud_msg(t, POINTS, u, u_dot, classes=rosbags_class))
                add(tip, cv.tip_msg(t, 1.0, a, classes=rosbags_class))
                add(wrench, cv.root_wrench_msg(t, b, c, classes=rosbags_class))
            j += 1
    return out


def pack_blocks(s: dict[str, np.ndarray], block: int) -> list[Block]:
    """Pack the same messages as rows, K periods at a time, entries in the runner's order."""
    out = []
    field_index = np.cumsum(s['field']) - 1
    for first in range(0, s['t'].size, block):
        sl = slice(first, first + block)
        t, field = s['t'][sl], s['field'][sl]
        rows = field_index[sl][field]
        tf, u, u_dot, loads = t[field], s['u'][rows], s['u_dot'][rows], s['loads'][rows]
        out.append([
            (topics.JOINT_STATES, t, cdr_rows.joint_state_rows(
                t, JOINTS, s['theta'][sl], s['dtheta'][sl], s['tau'][sl])),
            (topics.ESTIMATE_JOINT_STATES, t, cdr_rows.joint_state_rows(
                t, JOINTS, s['hat'][sl], s['dhat'][sl])),
            (topics.EFFORT_COMMAND, t, cdr_rows.effort_command_rows(s['command'][sl])),
            (topics.CLOCK_TOPIC, t, cdr_rows.clock_rows(t)),
            (topics.TRUTH_BEAM, tf, cdr_rows.beam_cloud_rows(tf, POINTS, u, u_dot)),
            (topics.TRUTH_TIP, tf, cdr_rows.tip_rows(tf, 1.0, loads[:, 0])),
            (topics.TRUTH_ROOT_WRENCH, tf, cdr_rows.root_wrench_rows(tf, loads[:, 1],
                                                                     loads[:, 2])),
            (topics.ESTIMATE_BEAM, tf, cdr_rows.beam_cloud_rows(tf, POINTS, u, u_dot)),
            (topics.ESTIMATE_TIP, tf, cdr_rows.tip_rows(tf, 1.0, loads[:, 3])),
            (topics.ESTIMATE_ROOT_WRENCH, tf, cdr_rows.root_wrench_rows(tf, loads[:, 4],
                                                                        loads[:, 5])),
        ])
    return out


def cpu(function: Callable[[], Any]) -> tuple[float, Any]:
    start = time.process_time()
    result = function()
    return time.process_time() - start, result


def sil_rtf(bag: Path | None, typed: bool, runs: int) -> float:
    """Best real-time factor of ``flexbeam sil`` (10 s) in a fresh process."""
    options = ['--bag', str(bag), '--overwrite'] if bag else ['--no-bag']
    code = (TYPED_ROWS if typed else '') + (
        'import sys\nfrom flexbeam_bringup.cli import main\n'
        f'sys.argv = {["flexbeam", "sil", "--no-progress", *options]!r}\nmain()\n')
    best = 0.0
    for _ in range(runs):
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             check=False).stdout
        found = re.search(r'real-time factor\s+([0-9.]+)', out)
        if found is None:
            raise SystemExit(f'no real-time factor in the output of flexbeam sil:\n{out}')
        best = max(best, float(found.group(1)))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--periods', type=int, default=10_000, help='1 ms periods (10 s)')
    parser.add_argument('--block', type=int, default=100, help='periods per block')
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--runs', type=int, default=5, help='flexbeam sil runs per variant')
    args = parser.parse_args()
    s = signals(args.periods)
    n = args.periods
    best: dict[str, float] = {}

    def keep(name: str, seconds: float) -> None:
        best[name] = min(best.get(name, np.inf), seconds / n * 1e6)

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for _ in range(args.repeat):
            seconds, typed = cpu(lambda: pack_typed(s))
            keep('pack_typed', seconds)
            seconds, blocks = cpu(lambda: pack_blocks(s, args.block))
            keep('pack_rows', seconds)
            recorder = Recorder(root / 'bag', overwrite=True, joints=JOINTS,
                                parameters_yaml=PARAMETERS)
            seconds, _ = cpu(lambda blocks=blocks, recorder=recorder: [
                recorder.write_block(entries) for entries in blocks])
            keep('write', seconds)
            recorder.close()
        rows = {topic.name: [row.tobytes() for entries in blocks for t, _, r in entries
                             if t is topic for row in r] for topic in topics.TOPICS}
        if rows != typed:
            raise SystemExit('the rows differ from the typed messages serialised by rosbags')
        messages = sum(len(v) for v in typed.values())
        rtf = {'rows': sil_rtf(root / 'sil', False, args.runs),
               'typed': sil_rtf(root / 'sil', True, args.runs),
               'no bag': sil_rtf(None, False, args.runs)}
    print(f'{n} periods of 1 ms, {messages / n:.1f} messages per period; CPU µs per period, '
          f'best of {args.repeat}:')
    print(f'  pack typed (build + rosbags serialise): {best["pack_typed"]:6.2f}')
    print(f'  pack rows (cdr_rows, blocks of {args.block}):   {best["pack_rows"]:6.2f}   '
          f'(ratio {best["pack_typed"] / best["pack_rows"]:.1f}x; bytes equal)')
    print(f'  write (rosbags Writer.write per message): {best["write"]:6.2f}  '
          f'({best["write"] * n / messages:.2f} per message)')
    print(f'  typed + write / rows + write: '
          f'{(best["pack_typed"] + best["write"]) / (best["pack_rows"] + best["write"]):.1f}x')
    print(f'flexbeam sil, 10 s, real-time factor (best of {args.runs}): rows {rtf["rows"]:.1f}, '
          f'typed {rtf["typed"]:.1f}, no bag {rtf["no bag"]:.1f}')


if __name__ == '__main__':
    main()

"""Real-time factor of the embedded closed loop (`flexbeam sil`), with and without recording.

For N = 4, 8 and 16 modes, runs the paper scenario (PD + G, k3 = 0, so every N runs the same
stable loop) for ``--duration`` simulated seconds, once recording every contract topic to a
bag in a temporary directory and once with no bag, and prints the real-time factors
(simulated / wall time of the loop) and their ratio. Each run is checked before it is timed:
the final joint error must be below its initial 0.17 rad. Usage::

    PYTHONPATH=... python benchmarks/sil.py [--duration 1.0]
"""

import argparse
import os
from pathlib import Path
import tempfile

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.params.schema import load_parameters


def rtf(modes: int, duration: float, bag: Path | None) -> float:
    params = load_parameters(None, [f'beam.modes:={modes}', 'controller.k3:=[0.0, 0.0, 0.0]'])
    loop = ClosedLoop(params)
    recorder = None
    if bag is not None:
        recorder = Recorder(bag, overwrite=True, joints=loop.joints,
                            parameters_yaml=params.to_ros_yaml())
    try:
        summary = loop.run(duration, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    if not summary.final_error_rad < 0.17:
        msg = f'N = {modes}: the loop did not converge (final |e| {summary.final_error_rad})'
        raise RuntimeError(msg)
    return summary.real_time_factor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=1.0, help='simulated time [s]')
    args = parser.parse_args()
    print(f'{"N":>3} {"RTF no bag":>11} {"RTF with bag":>13} {"bag / no bag":>13}')
    with tempfile.TemporaryDirectory() as tmp:
        for modes in (4, 8, 16):
            bare = rtf(modes, args.duration, None)
            recorded = rtf(modes, args.duration, Path(tmp) / f'bag_{modes}')
            print(f'{modes:>3} {bare:>11.3f} {recorded:>13.3f} {recorded / bare:>13.3f}',
                  flush=True)


if __name__ == '__main__':
    main()

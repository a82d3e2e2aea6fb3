"""Cost of one `Observer.update` (issue 7 target: p99 ≤ 0.2 ms), with and without the kernel.

Run: ``python benchmarks/observer_update.py [--updates K] [--modes 4 8 16 32] [--startup]``.
The samples are the recorded ``/joint_states`` of ``bags/paper`` (θ, θ̇, effort; decoded once,
before timing), fed in order as the runner and ``flexbeam eval`` feed them. For each number of
modes N it prints the CPU time per update (``time.process_time_ns`` around each call, so the
percentiles include the clock's ≈ 0.1 µs) as p50 / p99 / max in µs, for the compiled update
(`flexbeam_sim.model.compiled_observer`, numba) and for the numpy path
(``FLEXBEAM_COMPILED=0``), the ratio of the p99 to the 0.2 ms target (≤ 1 meets it) and the
speed-up of the kernel. Also the injected variant at N = 8, and an observer model with the
floating-frame and stiffening terms (numpy only: its Jacobian by differences of
``accelerations``). ``--startup`` measures instead, in fresh processes, the kernel's first
compilation (empty numba cache) and a later process's cache load (both include
``import numba``).
CPU time, because wall time on the shared machine depends on the load.
"""

import os

# One BLAS thread: threaded BLAS makes the small matrix operations far slower under load.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

from flexbeam_msgs_py.bag import BagReader
from flexbeam_msgs_py.conversions import joint_state_cdr_arrays
from flexbeam_msgs_py.parameters import load_parameters
from flexbeam_msgs_py.topics import JOINT_NAMES
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

TARGET_P99_US = 200.0
BAG = Path(__file__).resolve().parent.parent / 'bags' / 'paper'

_STARTUP = (
    'import time; t0 = time.process_time(); w0 = time.perf_counter(); '
    'from flexbeam_sim.model import ArmBeamModel, ModelParams; '
    'from flexbeam_sim.model.compiled_observer import update_kernel; import numpy as np; '
    'from flexbeam_msgs_py.parameters import load_parameters; '
    'm = ArmBeamModel(ModelParams.from_parameters(load_parameters(None, []))); '
    't1 = time.process_time(); w1 = time.perf_counter(); '
    'k = update_kernel(m, 1.0, np.ones(3), np.ones(3), None, np.zeros(3)); '
    'assert k is not None; '
    'print(time.process_time() - t1, time.perf_counter() - w1)'
)


def _samples(updates: int) -> list[tuple[float, np.ndarray, np.ndarray | None, np.ndarray]]:
    out = []
    with BagReader(BAG) as reader:
        for _topic, _t_ns, data in reader.raw_messages(['/joint_states']):
            s = joint_state_cdr_arrays(data, JOINT_NAMES)
            assert s.effort is not None
            out.append((s.t, s.position, s.velocity, s.effort))
            if len(out) == updates + 1:
                break
    return out


def _observer(overrides: list[str], compiled: bool) -> Observer:
    os.environ['FLEXBEAM_COMPILED'] = '1' if compiled else '0'
    params = load_parameters(None, overrides)
    observer = Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')),
                        params)
    os.environ.pop('FLEXBEAM_COMPILED')
    return observer


def _costs_us(observer: Observer, samples: list) -> np.ndarray:
    clock = time.process_time_ns
    costs = np.empty(len(samples))
    for k, (t, theta, dtheta, tau) in enumerate(samples):
        start = clock()
        observer.update(t, theta, dtheta, tau)
        costs[k] = clock() - start
    # The first update only initialises.
    result: np.ndarray = costs[1:] / 1e3
    return result


def _line(name: str, costs: np.ndarray) -> str:
    p50, p99, worst = np.percentile(costs, 50), np.percentile(costs, 99), costs.max()
    return (f'{name:>34}: p50 {p50:8.1f}  p99 {p99:8.1f}  max {worst:8.1f} µs   '
            f'p99 / target {p99 / TARGET_P99_US:6.3f}')


def _startup() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ('first compilation (empty cache)', 'cache load (later process)'):
            cpu, wall = subprocess.run([sys.executable, '-c', _STARTUP], env=env, check=True,
                                       capture_output=True, text=True).stdout.split()
            print(f'kernel start-up, {label}: {float(cpu):.2f} s CPU, {float(wall):.2f} s wall '
                  '(including import numba)')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--updates', type=int, default=5000, help='updates per case')
    parser.add_argument('--modes', type=int, nargs='+', default=[4, 8, 16, 32])
    parser.add_argument('--startup', action='store_true', help='measure the start-up only')
    args = parser.parse_args()
    if args.startup:
        _startup()
        return
    samples = _samples(args.updates)
    print(f'{len(samples) - 1} updates from {BAG} /joint_states, CPU time per update')
    cases = [(f'N = {n}', [f'beam.modes:={n}']) for n in args.modes]
    cases.append(('N = 8, injected', ['observer.variant:=injected']))
    for name, overrides in cases:
        compiled = _observer(overrides, compiled=True)
        numpy_path = _observer(overrides, compiled=False)
        kernel = _costs_us(compiled, samples) if compiled._kernel is not None else None
        reference = _costs_us(numpy_path, samples)
        if kernel is not None:
            print(_line(f'{name}, compiled', kernel))
        print(_line(f'{name}, numpy', reference))
        if kernel is not None:
            ratio = np.percentile(reference, 50) / np.percentile(kernel, 50)
            difference = np.abs(compiled.state - numpy_path.state).max()
            print(f'{"":>34}  kernel speed-up (p50) {ratio:6.1f}, final state difference '
                  f'{difference / np.abs(numpy_path.state).max():.1e} relative')
    physical = ['observer.model.preset:=physical']
    print(_line('physical observer model, numpy',
                _costs_us(_observer(physical, compiled=True), samples[: len(samples) // 10])))


if __name__ == '__main__':
    main()

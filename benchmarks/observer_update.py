"""Cost of one `Observer.update` (issue 7 target: p99 ≤ 0.2 ms), with and without the kernel.

Run: ``python benchmarks/observer_update.py [--updates K] [--modes 4 8 16 32] [--startup]``.
The samples are the recorded ``/joint_states`` of ``bags/paper`` (θ, θ̇, effort; decoded once,
before timing), fed in order as the runner and ``flexbeam eval`` feed them. For each number of
modes N it prints the CPU time per update (``time.process_time_ns`` around each call, so the
percentiles include the clock's ≈ 0.1 µs) as p50 / p99 / max in µs, for the compiled update
(`flexbeam_observer.compiled`, numba) and for the numpy path
(``sim.kernels:=numpy``), the ratio of the p99 to the 0.2 ms target (≤ 1 meets it) and the
speed-up of the kernel. Also the injected variant at N = 8, and an observer model with the
floating-frame and stiffening terms (numpy only: its Jacobian by differences of
``accelerations``). Then the batch figure, the kernel alone: CPU time per update of
``ObserverKernel.many`` (what the compiled loop and ``flexbeam eval`` pay per sample; the least
over repeated runs of 500 samples, which the machine's load inflates least) on the same
samples and, at N = 8, on synthetic samples (arm held near θ = (2.2, 1.7, 0.2) rad with
θ̇ = 0, τ = 0). ``--startup`` measures instead, in fresh processes, the kernel's first
compilation (empty numba cache) and a later process's cache load (both include ``import numba``).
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
from typing import Any

import numpy as np

from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.conversions import joint_state_arrays
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_msgs_py.topics import JOINT_NAMES
from flexbeam_observer.compiled import ObserverKernel
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

TARGET_P99_US = 200.0
ROOT = Path(__file__).resolve().parent.parent
BAG = ROOT / 'bags' / 'paper'
BATCH = 500

_STARTUP = (
    'import time; t0 = time.process_time(); w0 = time.perf_counter(); '
    'from flexbeam_sim.model import ArmBeamModel, ModelParams; '
    'from flexbeam_observer.compiled import update_kernel; import numpy as np; '
    'from flexbeam_msgs_py.params.schema import load_parameters; '
    'm = ArmBeamModel(ModelParams.from_parameters(load_parameters(None, []))); '
    't1 = time.process_time(); w1 = time.perf_counter(); '
    'k = update_kernel(m, 1.0, np.ones(3), np.ones(3), None, np.zeros(3)); '
    'assert k is not None; '
    'print(time.process_time() - t1, time.perf_counter() - w1)'
)


def _samples(updates: int) -> list[tuple[float, np.ndarray, np.ndarray | None, np.ndarray]]:
    out = []
    with BagReader(BAG) as reader:
        for _topic, _t_ns, msg in reader.messages(['/joint_states']):
            s = joint_state_arrays(msg, JOINT_NAMES)
            assert s.effort is not None
            out.append((s.t, s.position, s.velocity, s.effort))
            if len(out) == updates + 1:
                break
    return out


def _observer(overrides: list[str], compiled: bool) -> Observer:
    kernels = 'sim.kernels:=' + ('auto' if compiled else 'numpy')
    params = load_parameters(None, [*overrides, kernels])
    return Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')),
                    params)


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


def _kernel_rows(observer: Observer, samples: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    # The kernel's sample rows as `Observer.update` builds them, and the state they start from.
    observer.update(*samples[0])
    x0 = observer.state
    rows = []
    for sample in samples[1:]:
        observer.update(*sample)
        rows.append(observer._sample.copy())
    return np.array(rows), x0


def _synthetic_rows(updates: int) -> np.ndarray:
    # The brief's samples: 1 ms steps, θ = θ0 + 0.01 sin(t) rad, θ̇ = 0, τ = 0.
    rows = np.zeros((updates, 19))
    rows[:, 0] = 1e-3
    theta = np.array([2.2, 1.7, 0.2])
    k = np.arange(updates)[:, None]
    rows[:, 1:4] = theta + 0.01 * np.sin(k * 1e-3)
    rows[:, 10:13] = theta + 0.01 * np.sin((k + 1) * 1e-3)
    return rows


def _batch_us(kernels: list[ObserverKernel], rows: np.ndarray, x0: np.ndarray,
              repeats: int = 20) -> list[float]:
    # Least CPU time per update of ``many`` over ``repeats`` runs of the first BATCH rows, the
    # kernels taking turns (the same load for each).
    part = rows[:BATCH]
    outs = np.empty((len(part), 3 * (x0.shape[0] // 2) + 5))
    best = [np.inf] * len(kernels)
    for _ in range(repeats):
        for i, kernel in enumerate(kernels):
            start = time.process_time()
            kernel.many(part, x0, outs)
            best[i] = min(best[i], time.process_time() - start)
    return [b / len(part) * 1e6 for b in best]


def _batch(samples: list[Any], modes: list[int]) -> None:
    print(f'batch: ObserverKernel.many, least CPU time per update over runs of {BATCH} samples')
    cases = [(f'N = {n}', [f'beam.modes:={n}']) for n in modes]
    cases.append(('N = 8, injected', ['observer.variant:=injected']))
    for name, overrides in cases:
        observer = _observer(overrides, compiled=True)
        if observer._kernel is None:
            return
        kernels = [observer._kernel]
        runs = [('bags/paper', *_kernel_rows(observer, samples))]
        if name == 'N = 8':
            model = observer.model
            runs.append(('brief samples', _synthetic_rows(BATCH), np.ascontiguousarray(
                model.state(np.array([2.2, 1.7, 0.2]), np.zeros(model.n_modes)))))
        for label, rows, x0 in runs:
            costs = _batch_us(kernels, rows, x0)
            print(f'{name + ", " + label:>34}: {costs[0]:8.2f} µs per update')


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
    _batch(samples, args.modes)


if __name__ == '__main__':
    main()

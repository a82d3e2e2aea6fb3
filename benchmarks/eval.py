"""Speed of `flexbeam eval`: simulated seconds evaluated per CPU second, and where it goes.

Run: ``python benchmarks/eval.py [--bag bags/paper] [--seconds S] [--repeat R] [--processes P]
[--no-sweep]``. On the same recorded run (the paper bag by default, 10 s at 1 kHz):

1. ``flexbeam eval``'s work after start-up, the issue 7 figure (target ≥ 100× real time):
   CPU time of the read (stored parameters, the bag into arrays: `read_bag`) plus one offline
   evaluation (the Observer over every joint sample, then the metrics: `evaluate`), median of
   ``--repeat`` runs in this process, one BLAS thread; its parts: rosbags' typestore decode
   (`deserialize_cdr` of every message), the input guard (`InputGuard.admit_many`), the
   storage read, the conversions' readers and the series (the rest of the read), the compiled
   observer kernel (`ObserverKernel.many`) and the rest of the evaluation. The offline
   estimates are checked against the online ones in the bag (must agree to 1e-9).
2. Start-up of a fresh ``flexbeam eval`` process, separately: CPU time of a child process
   until flexbeam eval's modules are imported (numpy, scipy, numba, the flexbeam packages),
   and until the compiled kernels are loaded from numba's on-disk cache (the first
   evaluation of 10 ms of the bag, minus its own work).
3. The whole command a user waits for: fresh ``flexbeam eval BAG`` processes (the entry
   point's code, ``python -m flexbeam_bringup.cli``; output to a pipe, so no progress bar),
   numba's cache warm (one unmeasured run first), start-up included: median CPU time (user +
   system) and wall time of ``--processes`` runs, and the real-time factors they give, beside
   the figure of (1), which leaves the start-up out.
4. ``--sweep`` of 4 observer settings on 2 worker processes, against 4 sequential evaluations
   estimated from (1): the ratio is the parallel speed-up (ideal 2 on 2 free cores). The CPU
   time per setting, workers against this process, shows the overhead of the processes
   independently of how loaded the machine is.

Ratios within one run are what to compare; absolute times depend on the machine's load.
"""

import os

# One BLAS thread per process: the sweep's workers share 2 cores, and threaded BLAS makes the
# observer's small matrix operations far slower under load (docs/architecture.md).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
import functools
import json
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import time
from typing import Any

from flexbeam_bringup.eval_cli import (
    _setting_parameters,
    eval_parameters,
    stored_parameters,
)
from flexbeam_msgs_py.bag import reader as bag_reader
from flexbeam_msgs_py.node.input_guard import InputGuard
from flexbeam_observer import bag_series
from flexbeam_observer.bag_series import read_bag
from flexbeam_observer.evaluation import evaluate
from flexbeam_observer.sweep import parse_sweep, run_sweep

SWEEP = ['observer.kp=[22, 17, 8],[44, 34, 16]', 'observer.kd=[37, 10, 7],[74, 20, 14]']
"""Four settings: the paper's kp, kd (Table 2) and their doubles, in all combinations."""


class _Timed:
    # Replaces a class attribute (a method) with a wrapper that sums its calls' CPU time.
    def __init__(self, owner: Any, name: str) -> None:
        self.owner, self.name = owner, name
        self.method = getattr(owner, name)
        self.seconds = 0.0

    def __enter__(self) -> '_Timed':
        method = self.method

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.process_time()
            try:
                return method(*args, **kwargs)
            finally:
                self.seconds += time.process_time() - start

        setattr(self.owner, self.name, timed)
        return self

    def __exit__(self, *exc: object) -> None:
        setattr(self.owner, self.name, self.method)


def _kernel_class() -> Any:
    # The compiled observer kernel's class.
    from flexbeam_observer.compiled import ObserverKernel

    return ObserverKernel


def eval_breakdown(bag: Path, seconds: float | None = None, repeat: int = 5) -> dict[str, Any]:
    """CPU seconds of ``flexbeam eval BAG``'s read and evaluation, and of their parts.

    Each figure is the median over ``repeat`` runs (after one warm-up run that loads the
    kernels); ``rtf`` is simulated seconds per CPU second of read + evaluate (the bag is read
    whole; with ``seconds`` only the first seconds are evaluated and the read is prorated).
    """
    kernel = _kernel_class()
    runs: list[dict[str, float]] = []
    worst = float('nan')
    duration = simulated = 0.0
    for attempt in range(repeat + 1):
        with (_Timed(bag_reader, 'deserialize') as decode,
              _Timed(InputGuard, 'admit_many') as guard):
            # A fresh process parses the stored parameters once: no cached parse across runs.
            bag_series._parsed_parameters.cache_clear()
            start = time.process_time()
            params = eval_parameters(stored_parameters(bag), None, ())
            contents = read_bag(bag, tuple(params['joints']), None,
                                1.0 / float(params['sim.rate_hz']))
            read_s = time.process_time() - start
        series = contents.series
        duration = series.duration
        if seconds is not None:
            series = series.until(seconds)
        simulated = series.duration
        kernel_timer = _Timed(kernel, 'many') if kernel is not None else None
        if kernel_timer is not None:
            kernel_timer.__enter__()
        try:
            start = time.process_time()
            evaluation = evaluate(series, params, restarts=contents.restarts)
            evaluate_s = time.process_time() - start
        finally:
            if kernel_timer is not None:
                kernel_timer.__exit__()
        worst = max(evaluation.online_difference.values(), default=float('nan'))
        if attempt == 0:
            continue  # warm-up: first calls load the compiled kernels' caches
        kernel_s = kernel_timer.seconds if kernel_timer is not None else float('nan')
        read_part = read_s * simulated / duration
        runs.append({
            'read_s': read_s, 'read_decode_s': decode.seconds, 'read_guard_s': guard.seconds,
            'read_rest_s': read_s - decode.seconds - guard.seconds,
            'evaluate_s': evaluate_s, 'evaluate_kernel_s': kernel_s,
            'evaluate_rest_s': evaluate_s - kernel_s, 'total_s': read_part + evaluate_s})
    out: dict[str, Any] = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
    out.update(seconds=simulated, joint_samples=int(contents.series.joints.t.size),
               rtf=simulated / out['total_s'], rtf_evaluate_only=simulated / out['evaluate_s'],
               online_difference=worst, repeat=repeat)
    return out


_STARTUP = """
import json, os, sys, time
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')
from pathlib import Path
import flexbeam_bringup.cli  # the entry point: dispatcher and every registrar module
from flexbeam_observer import bag_series
from flexbeam_observer.bag_series import read_bag
from flexbeam_bringup.eval_cli import eval_parameters, stored_parameters
from flexbeam_observer.evaluation import evaluate
imported = time.process_time()
bag = Path(sys.argv[1])
params = eval_parameters(stored_parameters(bag), None, ())
series = read_bag(bag).series.until(0.01)
start = time.process_time()
evaluate(series, params)
first = time.process_time() - start
start = time.process_time()
evaluate(series, params)
second = time.process_time() - start
print(json.dumps({'imports_s': imported, 'kernel_load_s': first - second}))
"""


def startup(bag: Path) -> dict[str, float]:
    """Start-up of a fresh process (CPU s): interpreter and imports; compiled kernels' load.

    ``imports_s`` is the child's CPU time when ``flexbeam eval``'s modules are imported (the
    interpreter's own start included); ``kernel_load_s`` the first evaluation of 10 ms of the
    bag minus a second one: loading the compiled observer kernel (and velocity filter) from
    numba's cache, or compiling them when there is none.
    """
    result = subprocess.run([sys.executable, '-c', _STARTUP, str(bag)], capture_output=True,
                            text=True, check=True)
    figures: dict[str, float] = json.loads(result.stdout.strip().splitlines()[-1])
    return figures


def whole_command(bag: Path, processes: int = 5) -> dict[str, float]:
    """CPU and wall seconds of a fresh ``flexbeam eval BAG`` process, start-up included.

    Median (and least) over ``processes`` runs, after one unmeasured run that leaves numba's
    on-disk cache warm; CPU is the child's user + system time. ``rtf_cpu`` / ``rtf_wall``
    divide the bag's duration by them.
    """
    command = [sys.executable, '-m', 'flexbeam_bringup.cli', 'eval', str(bag)]
    cpu: list[float] = []
    wall: list[float] = []
    for attempt in range(processes + 1):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, check=True)
        elapsed = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if attempt:
            wall.append(elapsed)
            cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    duration = read_bag(bag).series.duration
    cpu_s, wall_s = statistics.median(cpu), statistics.median(wall)
    return {'cpu_s': cpu_s, 'wall_s': wall_s, 'cpu_min_s': min(cpu), 'wall_min_s': min(wall),
            'rtf_cpu': duration / cpu_s, 'rtf_wall': duration / wall_s,
            'processes': processes, 'seconds': duration}


def _print_breakdown(figures: dict[str, Any], boot: dict[str, float]) -> None:
    rows: list[tuple[str, float]] = [
        ('decode (rosbags typestore deserialize_cdr)', figures['read_decode_s']),
        ('input guard (InputGuard.admit_many)', figures['read_guard_s']),
        ('storage, readers, series, parameters (rest of the read)', figures['read_rest_s']),
        ('observer kernel (ObserverKernel.many)', figures['evaluate_kernel_s']),
        ('rest of evaluate (observer batch, estimates, metrics)', figures['evaluate_rest_s']),
    ]
    samples = figures['joint_samples']
    print(f'flexbeam eval after start-up, median of {figures["repeat"]} runs '
          f'({samples} joint samples):')
    print(f'  {"part":58s} {"CPU [s]":>8s} {"us/sample":>10s}')
    for label, value in rows:
        print(f'  {label:58s} {value:8.4f} {1e6 * value / samples:10.2f}')
    total = figures['read_s'] + figures['evaluate_s']
    print(f'  {"read + evaluate":58s} {total:8.4f} {1e6 * total / samples:10.2f}')
    print(f'  RTF {figures["rtf"]:.1f} (target 100: ratio {figures["rtf"] / 100.0:.2f}); '
          f'evaluate alone {figures["rtf_evaluate_only"]:.1f}; offline - online '
          f'{figures["online_difference"]:.1e}')
    print(f'start-up of a fresh process (CPU s, not in the RTF): imports {boot["imports_s"]:.2f}'
          f' (interpreter, numpy, scipy, numba, flexbeam), compiled kernels loaded '
          f'{boot["kernel_load_s"]:.2f}')


def whole_command_line(whole: dict[str, float], figures: dict[str, Any]) -> str:
    """Format the whole-command figure beside the after-start-up one (the issue's)."""
    return (f'whole command, fresh `flexbeam eval` processes (start-up included, numba cache '
            f'warm), median of {whole["processes"]}: CPU {whole["cpu_s"]:.2f} s (least '
            f'{whole["cpu_min_s"]:.2f}), RTF {whole["rtf_cpu"]:.1f}; wall {whole["wall_s"]:.2f} s '
            f'(least {whole["wall_min_s"]:.2f}), RTF {whole["rtf_wall"]:.1f}; after start-up '
            f'(the issue\'s figure) RTF {figures["rtf"]:.1f}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--bag', type=Path, default=Path('bags/paper'))
    parser.add_argument(
        '--seconds', type=float, default=None, help='evaluate only the first S seconds of the bag'
    )
    parser.add_argument('--repeat', type=int, default=5, help='timed runs (median)')
    parser.add_argument('--processes', type=int, default=5,
                        help='fresh `flexbeam eval` processes timed (median)')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--no-sweep', action='store_true', help='skip the --sweep timing')
    args = parser.parse_args()

    figures = eval_breakdown(args.bag, args.seconds, args.repeat)
    if not figures['online_difference'] <= 1e-9:
        raise SystemExit(
            f'offline estimates differ from the online ones by {figures["online_difference"]:.3e}'
        )
    print(f'bag {args.bag}: {figures["seconds"]:.3f} s simulated; {os.cpu_count()} cores, '
          f'load average {os.getloadavg()[0]:.2f}')
    _print_breakdown(figures, startup(args.bag))
    print(whole_command_line(whole_command(args.bag, args.processes), figures))
    if args.no_sweep:
        return

    contents = read_bag(args.bag)
    series = contents.series if args.seconds is None else contents.series.until(args.seconds)
    stored = stored_parameters(args.bag)
    params = eval_parameters(stored, None, ())
    simulated = series.duration
    start, cpu = time.perf_counter(), time.process_time()
    evaluate(series, params, restarts=contents.restarts)
    single_s = time.perf_counter() - start
    single_cpu = time.process_time() - cpu
    settings = parse_sweep(SWEEP)
    build = functools.partial(_setting_parameters, stored, None, ())
    start, children = time.perf_counter(), _children_cpu()
    rows = run_sweep(series, build, settings, workers=args.workers)
    sweep_s = time.perf_counter() - start
    sweep_cpu = _children_cpu() - children  # the workers' CPU, collected when the pool exits
    assert len(rows) == len(settings)
    print(f'{"step":44s} {"wall [s]":>9s} {"sim s / wall s":>15s} {"CPU [s]":>8s}')
    print(
        f'{"evaluate (1 setting)":44s} {single_s:9.2f} {simulated / single_s:15.3f} '
        f'{single_cpu:8.2f}'
    )
    label = f'--sweep {len(settings)} settings, {args.workers} workers'
    print(
        f'{label:44s} {sweep_s:9.2f} {len(settings) * simulated / sweep_s:15.3f} {sweep_cpu:8.2f}'
    )
    ideal = min(args.workers, len(settings))
    print(
        f'sweep speed-up over {len(settings)} sequential evaluations: '
        f'{len(settings) * single_s / sweep_s:.2f}x wall (ideal {ideal}); '
        f'CPU per setting in a worker / in this process: '
        f'{sweep_cpu / len(settings) / single_cpu:.2f} (1 = no parallel overhead)'
    )


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


if __name__ == '__main__':
    main()

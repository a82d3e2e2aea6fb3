"""Speed of `flexbeam eval`: simulated seconds evaluated per wall second.

Run: ``python benchmarks/eval.py [--bag bags/paper] [--seconds S]``. Three timings on the same
recorded run (the paper bag by default, 10 s at 1 kHz):

1. reading the bag into arrays (BagReader + conversions + input guard);
2. one offline evaluation (the Observer over every joint sample, then the metrics), after a
   short warm-up that loads the compiled observer kernel; its estimates are checked against
   the online ones in the bag (must agree to 1e-9);
3. ``--sweep`` of 4 observer settings on 2 worker processes, against 4 sequential evaluations
   estimated from (2): the ratio is the parallel speed-up (ideal 2 on 2 free cores). The CPU
   time per setting, workers against this process, shows the overhead of the processes
   independently of how loaded the machine is.

Ratios within one run are what to compare; absolute times depend on the machine's load.
"""

import os

# One BLAS thread per process: the sweep's workers share 2 cores, and threaded BLAS makes the
# observer's small matrix operations far slower under load (docs/design.md, observer notes).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
import functools
from pathlib import Path
import resource
import time

from flexbeam_observer.bag_series import read_bag
from flexbeam_observer.eval_cli import (
    _setting_parameters,
    eval_parameters,
    stored_parameters,
)
from flexbeam_observer.evaluation import evaluate
from flexbeam_observer.sweep import parse_sweep, run_sweep

SWEEP = ['observer.kp=[22, 17, 8],[44, 34, 16]', 'observer.kd=[37, 10, 7],[74, 20, 14]']
"""Four settings: the paper's kp, kd (Table 2) and their doubles, in all combinations."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--bag', type=Path, default=Path('bags/paper'))
    parser.add_argument(
        '--seconds', type=float, default=None, help='evaluate only the first S seconds of the bag'
    )
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args()

    start = time.perf_counter()
    contents = read_bag(args.bag)
    read_s = time.perf_counter() - start
    series = contents.series
    recorded = series.duration
    if args.seconds is not None:
        series = series.until(args.seconds)
    stored = stored_parameters(args.bag)
    params = eval_parameters(stored, None, ())
    simulated = series.duration

    # Warm-up: the compiled observer kernel (numba, if installed) loads its cache on first use.
    evaluate(series.until(0.01), params)
    start, cpu = time.perf_counter(), time.process_time()
    evaluation = evaluate(series, params, restarts=contents.restarts)
    single_s = time.perf_counter() - start
    single_cpu = time.process_time() - cpu
    worst = max(evaluation.online_difference.values(), default=float('nan'))
    if not worst <= 1e-9:
        raise SystemExit(f'offline estimates differ from the online ones by {worst:.3e}')

    settings = parse_sweep(SWEEP)
    build = functools.partial(_setting_parameters, stored, None, ())
    start, children = time.perf_counter(), _children_cpu()
    rows = run_sweep(series, build, settings, workers=args.workers)
    sweep_s = time.perf_counter() - start
    sweep_cpu = _children_cpu() - children  # the workers' CPU, collected when the pool exits
    assert len(rows) == len(settings)

    print(
        f'bag {args.bag}: {series.joints.t.size} joint samples, {simulated:.3f} s simulated; '
        f'{os.cpu_count()} cores; offline vs online max difference {worst:.1e}'
    )
    print(f'{"step":44s} {"wall [s]":>9s} {"sim s / wall s":>15s} {"CPU [s]":>8s}')
    label = f'read bag -> arrays (all {recorded:.1f} s)'
    print(f'{label:44s} {read_s:9.2f} {recorded / read_s:15.2f}')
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

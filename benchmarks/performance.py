"""Issue 7's performance targets: each figure, its ratio to the target, and its accuracy.

Run: ``python benchmarks/performance.py [--quick]`` (PYTHONPATH as in the README). Times are
CPU seconds of this process (``time.process_time``), single core, one BLAS thread: on a shared
machine wall time depends on the other jobs, CPU time much less (docs/performance.md). A
real-time factor (RTF) is simulated seconds per CPU second.

1. Plant alone, fixed step 1 kHz, default discretisation (N = 8): RTF (target ≥ 100), with the
   accuracy it runs at: relative errors of the first three coupled free-arm frequencies
   against a converged N = 32 model, of the clamped frequencies against the analytical
   Euler–Bernoulli values, the RK4 sub-step's own frequency error, and the energy drift over
   the run (τ = 0, g = 0, 5 cm initial tip deflection; exact flow: constant energy).
2. Full embedded loop (plant + observer + controller, 1 kHz, recording the bag): RTF
   (target ≥ 30) with the defaults of ``flexbeam sil`` (eq. 51 with the filtered k3), without
   the bag, with PD + G (k3 = 0), and the CPU µs per period of each part of the loop.
3. Observer update on the paper bag's joint samples: p50 / p99 / max CPU time (target p99 ≤
   0.2 ms).
4. ``flexbeam eval`` of the paper bag (reading the bag, the observer over every sample, the
   metrics): RTF (target ≥ 100), its parts, checked against the bag's online estimates.
5. Cost linear in duration: the loop's CPU time per simulated second at two durations; memory:
   peak RSS of a child process recording a bag for a short and a 10× longer run.
6. Cost against the number of modes N = 4, 8, 16, 32: plant period, observer update, and the
   loop with the bag (PD + G, plant and observer at N modes).
"""

from __future__ import annotations

import os

# One BLAS thread: threaded BLAS makes the small matrix operations far slower under load.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from collections.abc import Callable
import json
from pathlib import Path
import subprocess
import sys
import tempfile
import time
from typing import Any

import eval as eval_benchmark  # benchmarks/eval.py, beside this script
import numpy as np
import plant as plant_benchmark  # benchmarks/plant.py, beside this script

from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_observer.bag_series import read_bag
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant

POSE = np.array([2.2, 1.7, 0.2])
PD_G = 'controller.k3:=[0.0, 0.0, 0.0]'
TARGETS = {'plant_rtf': 100.0, 'loop_rtf': 30.0, 'observer_p99_ms': 0.2, 'eval_rtf': 100.0}


def cpu(function: Callable[[], object]) -> float:
    """CPU seconds of one call."""
    start = time.process_time()
    function()
    return time.process_time() - start


def plant_figures(duration: float) -> dict[str, Any]:
    """Plant alone at N = 8 (``benchmarks/plant.py``'s headline run): RTF, drift, accuracy."""
    run = plant_benchmark.timed_run(8, round(duration * plant_benchmark.RATE_HZ))
    return {
        'rtf': run.rtf,
        'us_per_period': run.us_per_period,
        'substeps': run.substeps,
        'energy_drift': run.drift,
        'duration_s': duration,
        **plant_benchmark.accuracy(run.substeps),
    }


def loop_rtf(duration: float, bag: Path | None, law: tuple[str, ...] = ()) -> tuple[float, float]:
    """(RTF, final |e| [rad]) of the embedded loop (default law, or ``law`` overrides)."""
    params = load_parameters(None, list(law))
    loop = ClosedLoop(params)
    recorder = None
    if bag is not None:
        recorder = Recorder(bag, overwrite=True, joints=loop.joints,
                            parameters_yaml=params.to_ros_yaml())
    result: dict[str, object] = {}
    try:
        spent = cpu(lambda: result.setdefault('summary', loop.run(duration, recorder)))
    finally:
        if recorder is not None:
            recorder.close()
    summary = result['summary']
    return duration / spent, float(summary.final_error_rad)  # type: ignore[attr-defined]


class _Timed:
    # Wraps a bound method and sums the CPU time of its calls.
    def __init__(self, method: Callable[..., Any]) -> None:
        self.method = method
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        start = time.thread_time()
        try:
            return self.method(*args, **kwargs)
        finally:
            self.seconds += time.thread_time() - start
            self.calls += 1


def loop_breakdown(duration: float, bag: Path) -> dict[str, float]:
    """CPU µs per 1 ms period of each part of the loop with the bag (default law, N = 8).

    The parts of the compiled loop (``ClosedLoop.run`` → ``_run_compiled``), each wrapped with
    a CPU timer: the compiled call (plant step, observer update, controller law and the
    outputs of 100 periods, `compiled_loop.kernel`), the runner's state sync around it
    (`PeriodRunner.run` minus the call), the bulk CDR packing (``bag.cdr_rows``),
    the bag writes (``Recorder.write_block``), the summary (``SummaryTracker.observe_many``);
    ``loop`` is the rest (the chunk loop's lines, the field products Φ q and Φ̂ q̂, the
    Python-path samples: the first one and the hand-overs). Each wrapper adds ≈ 0.3 µs per
    call, counted in its part (a few calls per 100 periods).
    """
    from flexbeam_bringup import compiled_loop
    from flexbeam_bringup.summary import SummaryTracker
    from flexbeam_msgs_py.bag import cdr_rows

    params = load_parameters(None, [])
    loop = ClosedLoop(params)
    recorder = Recorder(bag, overwrite=True, joints=loop.joints,
                        parameters_yaml=params.to_ros_yaml())
    kernel = _Timed(compiled_loop.kernel())
    owners: dict[str, tuple[Any, tuple[str, ...]]] = {
        'runner (PeriodRunner.run)': (compiled_loop.PeriodRunner, ('run',)),
        'pack CDR rows (bag.cdr_rows)': (cdr_rows, (
            'joint_state_rows', 'effort_command_rows', 'clock_rows',
            'beam_cloud_rows', 'tip_rows', 'root_wrench_rows')),
        'bag writes (Recorder.write_block)': (recorder, ('write_block',)),
        'summary (SummaryTracker.observe_many)': (SummaryTracker, ('observe_many',)),
    }
    timers: dict[str, list[_Timed]] = {}
    originals: list[tuple[Any, str, Any]] = [(compiled_loop, 'kernel', compiled_loop.kernel)]
    compiled_loop.kernel = lambda: kernel  # type: ignore[assignment]
    for name, (owner, attributes) in owners.items():
        timers[name] = []
        for attribute in attributes:
            original = getattr(owner, attribute)
            originals.append((owner, attribute, original))
            timer = _Timed(original)
            timers[name].append(timer)
            if isinstance(owner, type):
                # An unbound method: the wrapper must bind like a function.
                setattr(owner, attribute, lambda self, *a, _t=timer, **k: _t(self, *a, **k))
            else:
                setattr(owner, attribute, timer)
    try:
        total = cpu(lambda: loop.run(duration, recorder))
    finally:
        recorder.close()
        for owner, attribute, original in originals:
            setattr(owner, attribute, original)
    periods = round(duration * 1000.0)
    out = {name: 1e6 * sum(t.seconds for t in group) / periods for name, group in timers.items()}
    runner = out.pop('runner (PeriodRunner.run)')
    parts = {'compiled periods (kernel: plant, observer, law)': 1e6 * kernel.seconds / periods,
             'state sync (PeriodRunner.run around the kernel)': runner
             - 1e6 * kernel.seconds / periods}
    parts.update(out)
    parts['loop (the runner itself)'] = 1e6 * total / periods - sum(parts.values())
    parts['total'] = 1e6 * total / periods
    parts['kernel calls per 1000 periods'] = 1e3 * kernel.calls / periods
    return parts


def observer_update_times(bag: Path, samples: int, modes: int | None = None) -> np.ndarray:
    """CPU seconds of each `Observer.update` over the bag's first joint samples."""
    series = read_bag(bag).series.joints
    overrides = [] if modes is None else [f'observer.beam.modes:={modes}']
    params = load_parameters(None, overrides)
    observer = Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')),
                        params)
    count = min(samples, series.t.size)
    times = np.empty(count)
    velocity, effort = series.velocity, series.effort
    assert velocity is not None
    assert effort is not None
    clock = time.thread_time
    for k in range(count):
        start = clock()
        observer.update(series.t[k], series.position[k], velocity[k], effort[k])
        times[k] = clock() - start
    return times[1:]  # the first sample only initialises


def eval_figures(bag: Path, seconds: float | None) -> dict[str, Any]:
    """RTF of ``flexbeam eval BAG`` (bag read + one offline evaluation) and its parts.

    benchmarks/eval.py's figures: CPU time of what the command does after start-up (stored
    parameters, the bag read into arrays with ``read_bag``, the observer over every joint
    sample with the metrics: ``evaluate``), median of 5 runs, with the storage read, input
    guard, decoding, observer kernel and the rest; the largest difference of the offline
    estimates to the online ones in the bag; and, apart, the start-up of a fresh process
    (imports, the compiled kernels' cache load) and the whole command a user waits for (fresh
    ``flexbeam eval BAG`` processes, start-up included: CPU, wall, their RTF; the whole bag).
    ``seconds`` evaluates only the first seconds (the bag is read whole, its time prorated).
    """
    figures = eval_benchmark.eval_breakdown(bag, seconds)
    figures['startup'] = eval_benchmark.startup(bag)
    figures['whole_command'] = eval_benchmark.whole_command(bag)
    return figures


_CHILD = """
import os, resource, sys, tempfile
from pathlib import Path
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.params.schema import load_parameters
params = load_parameters(None, ['controller.k3:=[0.0, 0.0, 0.0]'])
loop = ClosedLoop(params)
with tempfile.TemporaryDirectory() as tmp:
    recorder = Recorder(Path(tmp) / 'bag', overwrite=True, joints=loop.joints,
                        parameters_yaml=params.to_ros_yaml())
    loop.run(float(sys.argv[1]), recorder)
    recorder.close()
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


_NUMPY_LOOP = """
import os, sys, tempfile
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import performance
with tempfile.TemporaryDirectory() as tmp:
    print(performance.loop_rtf(float(sys.argv[1]), Path(tmp) / 'bag', ('sim.kernels:=numpy',))[0])
"""


def numpy_loop_rtf(duration: float) -> float:
    """Loop + bag RTF without the compiled kernels (``sim.kernels:=numpy``, a fresh process)."""
    out = subprocess.run([sys.executable, '-c', _NUMPY_LOOP, str(duration),
                          str(Path(__file__).resolve().parent)], check=True,
                         capture_output=True, text=True)
    return float(out.stdout.split()[-1])


def peak_rss_mb(duration: float) -> float:
    """Peak RSS [MB] of a fresh process that records a loop of ``duration`` simulated s."""
    out = subprocess.run([sys.executable, '-c', _CHILD, str(duration)], check=True,
                         capture_output=True, text=True, env=os.environ.copy())
    return int(out.stdout.split()[-1]) / 1024.0


def plant_period_us(modes: int, periods: int) -> tuple[float, int]:
    """CPU µs per 1 ms plant period at N modes, and the RK4 sub-steps."""
    model = ArmBeamModel(ModelParams(modes=modes, gravity=0.0))
    plant = Plant(model, rate_hz=1000.0, theta0=POSE, tip0=0.02)
    zero = np.zeros(3)

    def run() -> None:
        for _ in range(periods):
            plant.step(zero)

    return 1e6 * cpu(run) / periods, plant.integrator.substeps


def ratio_line(name: str, value: float, target: float, unit: str, higher_better: bool,
               note: str) -> str:
    ratio = value / target if higher_better else target / value
    verdict = 'met' if ratio >= 1.0 else 'NOT met'
    bound = '>=' if higher_better else '<='
    return (f'{name:34s} {value:10.3g} {unit:6s} target {bound} {target:g}: '
            f'{ratio:7.3f} of target ({verdict}); {note}')


def _commit() -> str:
    # The measured code: the git commit of the checkout, '+' when it has local changes.
    try:
        head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return head + ('+' if dirty else '')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--quick', action='store_true',
                        help='short runs (about a minute on an idle core)')
    parser.add_argument('--bag', type=Path, default=Path('bags/paper'))
    parser.add_argument('--json', type=Path, help='also write the figures as JSON')
    parser.add_argument('--memory', type=float, nargs=2, metavar=('SHORT', 'LONG'),
                        help='durations [s] of the memory check (default 10 100, '
                        '--quick 1 10)')
    args = parser.parse_args()
    plant_s, loop_s, updates, eval_s = (2.0, 1.0, 1000, 1.0) if args.quick else (
        10.0, 3.0, 5000, None)
    memory = tuple(args.memory) if args.memory else (1.0, 10.0) if args.quick else (
        10.0, 100.0)
    out: dict[str, Any] = {'cpu_count': os.cpu_count(), 'quick': args.quick,
                           'utc': time.strftime('%Y-%m-%d %H:%M', time.gmtime()),
                           'load_average_start': os.getloadavg()[0], 'commit': _commit()}

    plant = plant_figures(plant_s)
    out['plant'] = plant
    with tempfile.TemporaryDirectory() as tmp:
        # Warm-up: first calls load the compiled kernels' caches and fill the code paths.
        loop_rtf(0.2, Path(tmp) / 'bag_warm_up')
        loop_bag, loop_e = loop_rtf(loop_s, Path(tmp) / 'bag')
        loop_bare, _ = loop_rtf(loop_s, None)
        loop_pd, _ = loop_rtf(loop_s, Path(tmp) / 'bag_pd', (PD_G,))
        long_bag, _ = loop_rtf(2 * loop_s, Path(tmp) / 'bag_long')
        breakdown = loop_breakdown(loop_s, Path(tmp) / 'bag_parts')
    out['loop'] = {'rtf_bag': loop_bag, 'rtf_no_bag': loop_bare, 'final_error_rad': loop_e,
                   'rtf_bag_pd_g': loop_pd, 'duration_s': loop_s,
                   'rtf_bag_double_duration': long_bag, 'us_per_period': breakdown,
                   'rtf_bag_numpy': numpy_loop_rtf(0.3 if args.quick else 1.0)}
    times = observer_update_times(args.bag, updates)
    observer = {'p50_ms': 1e3 * float(np.percentile(times, 50)),
                'p99_ms': 1e3 * float(np.percentile(times, 99)),
                'max_ms': 1e3 * float(times.max()), 'updates': int(times.size)}
    out['observer'] = observer
    evaluation = eval_figures(args.bag, eval_s)
    out['eval'] = evaluation
    rss = {f'{d:g}s': peak_rss_mb(d) for d in memory}
    out['memory_peak_rss_mb'] = rss
    scaling = {}
    scaling_s = 0.2 if args.quick else 1.0
    with tempfile.TemporaryDirectory() as tmp:
        for n in (4, 8, 16, 32):
            period, substeps = plant_period_us(n, 200 if n < 32 else 50)
            update = observer_update_times(args.bag, 300, modes=n)
            # PD + G: the same stable loop at every N (as benchmarks/sil.py).
            loop_n, _ = loop_rtf(scaling_s, Path(tmp) / f'bag_{n}', (f'beam.modes:={n}', PD_G))
            scaling[n] = {'plant_us_per_period': period, 'substeps': substeps,
                          'observer_p50_ms': 1e3 * float(np.median(update)),
                          'observer_p99_ms': 1e3 * float(np.percentile(update, 99)),
                          'loop_bag_us_per_period': 1e3 / loop_n}
    out['modes_scaling'] = scaling

    accuracy = (
        f"N = 8, coupled f1-3 {', '.join(f'{f:.3f}' for f in plant['coupled_hz'])} Hz, "
        f"error vs N = 32 {', '.join(f'{e:+.1e}' for e in plant['coupled_error_vs_n32'])}, "
        f"RK4 {', '.join(f'{e:+.0e}' for e in plant['rk4_frequency_error'])}, "
        f"energy drift {plant['energy_drift']:.1e} over {plant_s:g} s")
    print(f'CPU time, single core, {os.cpu_count()} cores on the machine'
          f'{" (--quick)" if args.quick else ""}')
    print(ratio_line('plant alone, 1 kHz, N = 8 (RTF)', plant['rtf'], TARGETS['plant_rtf'],
                     '', True, f"{plant['us_per_period']:.0f} us/period, "
                     f"{plant['substeps']} RK4 sub-steps; {accuracy}"))
    print(ratio_line('full loop + bag, 1 kHz (RTF)', loop_bag, TARGETS['loop_rtf'], '', True,
                     f'{loop_s:g} s, default law, final |e| {loop_e:.3f} rad; without bag RTF '
                     f"{loop_bare:.3g}; PD + G with bag {loop_pd:.3g}; numpy only "
                     f"(sim.kernels:=numpy) {out['loop']['rtf_bag_numpy']:.3g}; "
                     f"clamped modes 1-3 error "
                     f"{max(abs(e) for e in plant['clamped_error_vs_analytical']):.0e}"))
    print('  loop with bag, CPU us per 1 ms period: ' + ', '.join(
        f'{name} {value:.1f}' for name, value in breakdown.items()))
    print(ratio_line('observer update p99', observer['p99_ms'], TARGETS['observer_p99_ms'],
                     'ms', False, f"p50 {observer['p50_ms']:.3f} ms, max "
                     f"{observer['max_ms']:.3f} ms over {observer['updates']} paper-bag samples"))
    print(ratio_line('flexbeam eval, paper bag (RTF)', evaluation['rtf'], TARGETS['eval_rtf'],
                     '', True, f"{evaluation['seconds']:.3g} s evaluated, offline - online "
                     f"{evaluation['online_difference']:.1e}; read bag {evaluation['read_s']:.3f}"
                     f" CPU s (decode {evaluation['read_decode_s']:.3f}"
                     f", input guard {evaluation['read_guard_s']:.4f}, rest "
                     f"{evaluation['read_rest_s']:.3f}), evaluate {evaluation['evaluate_s']:.3f}"
                     f" CPU s (observer kernel {evaluation['evaluate_kernel_s']:.3f}; RTF "
                     f"{evaluation['rtf_evaluate_only']:.3g} without reading); median of "
                     f"{evaluation['repeat']}; start-up of a process apart: imports "
                     f"{evaluation['startup']['imports_s']:.2f}, kernels loaded "
                     f"{evaluation['startup']['kernel_load_s']:.2f} CPU s"))
    print('  ' + eval_benchmark.whole_command_line(evaluation['whole_command'], evaluation))
    print(f'linear in duration: loop RTF {loop_bag:.3g} at {loop_s:g} s, {long_bag:.3g} at '
          f'{2 * loop_s:g} s (ratio {long_bag / loop_bag:.3f}, 1 = linear)')
    first, second = rss.values()
    print(f'memory flat: peak RSS {first:.1f} MB ({memory[0]:g} s), {second:.1f} MB '
          f'({memory[1]:g} s): ratio {second / first:.3f}')
    print(f"{'N':>3} {'plant us/period':>16} {'substeps':>9} {'obs p50 ms':>11} "
          f"{'obs p99 ms':>11} {'loop+bag us':>12} {'plant / N=8':>12} {'obs / N=8':>10}")
    for n, row in scaling.items():
        print(f"{n:>3} {row['plant_us_per_period']:>16.0f} {row['substeps']:>9d} "
              f"{row['observer_p50_ms']:>11.3f} {row['observer_p99_ms']:>11.3f} "
              f"{row['loop_bag_us_per_period']:>12.0f} "
              f"{row['plant_us_per_period'] / scaling[8]['plant_us_per_period']:>12.2f} "
              f"{row['observer_p50_ms'] / scaling[8]['observer_p50_ms']:>10.2f}")
    out['load_average_end'] = os.getloadavg()[0]
    print(f"commit {out['commit']}, {out['utc']} UTC, load average "
          f"{out['load_average_start']:.1f} -> {out['load_average_end']:.1f}")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2, default=str), encoding='utf-8')


if __name__ == '__main__':
    main()

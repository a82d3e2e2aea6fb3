"""Issue 7's plant target: real-time factor of the plant alone, fixed step at 1 kHz.

The headline figure is measured exactly as ``benchmarks/performance.py`` does (its plant
part): default discretisation N = 8, 10 s from the paper's pose with a 5 cm initial tip
deflection, τ = 0 and g = 0 (the exact flow conserves energy), the CPU time of each
``Plant.step`` summed (``time.process_time``, this process, one BLAS thread: on a shared
machine wall time depends on the other jobs, CPU time much less). RTF = simulated s / CPU s,
target ≥ 100 (≤ 10 µs per 1 ms period). Printed with the accuracy it runs at: errors of the
first three coupled free-arm frequencies against N = 32, the RK4 sub-step's own frequency error,
the clamped frequencies against the analytical Euler–Bernoulli values, and the energy drift.

Then the cost against the number of modes, N = 4, 8, 16, 32, with the compiled period (numba,
extra ``fast``) and with the numpy path (``sim.kernels:=numpy``, the python3.12 CI): µs per
period, RTF, RK4 sub-steps, energy drift (checked < 1e-3 before a timing is reported), and
the largest difference between the two paths' states after the numpy run (same numbers). The
numpy runs are shorter (``--numpy-periods``): at N = 32 a period costs ≈ 8 ms there.

Last the same figures for the full model, floating frame and geometric stiffening on (the
model that agrees with Exudyn's ANCF beam, docs/performance.md "peers"; g = 0 as above, so
the beam weight is moot), N = 4, 8, 16 (``--full-modes``), with its cost against the paper
model's compiled period at the same N in this run (full/paper).

Run: ``python benchmarks/plant.py [--duration 10] [--numpy-periods 300] [--full-modes 4 8 16]``.
"""

from __future__ import annotations

import os

# One BLAS thread: threaded BLAS makes small matrix operations far slower under load.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from dataclasses import dataclass
import time

import numpy as np
from numpy.typing import NDArray

from flexbeam_sim.cli import modes_report
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.plant import Plant

POSE = np.array([2.2, 1.7, 0.2])
TARGET_RTF = 100.0
RATE_HZ = 1000.0


@dataclass(frozen=True)
class Run:
    """One timed plant run: CPU µs per period, max relative energy drift, final state."""

    us_per_period: float
    drift: float
    substeps: int
    compiled: bool
    state: NDArray[np.float64]

    @property
    def rtf(self) -> float:
        """Simulated seconds per CPU second."""
        return 1e6 / (RATE_HZ * self.us_per_period)


def timed_run(modes: int, periods: int, use_numpy: bool = False, full: bool = False) -> Run:
    """
    Step the plant ``periods`` times (τ = 0, g = 0), timing each ``Plant.step``.

    ``full``: the floating-frame and geometric-stiffening terms on (else the paper model).
    """
    model = ArmBeamModel(ModelParams(modes=modes, gravity=0.0, floating_frame=full,
                                     geometric_stiffening=full))
    plant = Plant(model, rate_hz=RATE_HZ, theta0=POSE, tip0=0.05,
                  kernels='numpy' if use_numpy else 'auto')
    e0 = plant.energy()
    zero = np.zeros(3)
    drift = 0.0
    spent = 0.0
    for k in range(periods):
        start = time.process_time()
        plant.step(zero)
        spent += time.process_time() - start
        if k % 100 == 99:
            drift = max(drift, abs(plant.energy() / e0 - 1.0))
    drift = max(drift, abs(plant.energy() / e0 - 1.0))
    if drift > 1e-3:
        msg = f'N = {modes}: energy drift {drift:.2e} exceeds 1e-3, timing not reported'
        raise SystemExit(msg)
    return Run(1e6 * spent / periods, drift, plant.integrator.substeps,
               plant.integrator.kernel is not None, plant.state.copy())


def rk4_frequency_error(omega_h: float) -> float:
    """Relative frequency error of one RK4 step on ẍ = −ω²x at ω h (arg R(iωh)/(ωh) − 1)."""
    z = 1j * omega_h
    amplification = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    return float(np.angle(amplification) / omega_h - 1.0)


def accuracy(substeps: int) -> dict[str, list[float]]:
    """
    Accuracy of the default discretisation N = 8 at the pose, with ``substeps`` RK4 sub-steps.

    Returns
    -------
    dict
        ``coupled_hz`` (first three coupled free-arm frequencies [Hz]), ``coupled_error_vs_n32``
        (relative, against N = 32), ``clamped_error_vs_analytical`` (clamped modes 1-3 against
        the Euler–Bernoulli values) and ``rk4_frequency_error`` (the sub-step's own error).
    """
    report = modes_report(ArmBeamModel(ModelParams()), POSE)
    coupled = np.array(report['coupled_free_hz'][:3])
    reference = np.array(modes_report(ArmBeamModel(ModelParams(modes=32)), POSE)
                         ['coupled_free_hz'][:3])
    h = 1.0 / (RATE_HZ * substeps)
    return {
        'coupled_hz': coupled.tolist(),
        'coupled_error_vs_n32': (coupled / reference - 1.0).tolist(),
        'clamped_error_vs_analytical': list(report['relative_error'][:3]),
        'rk4_frequency_error': [rk4_frequency_error(2 * np.pi * f * h) for f in coupled],
    }


def startup_seconds() -> tuple[bool, float, float]:
    """Whether the kernel is available; CPU and wall s of ``import numba`` + the first kernel."""
    cpu, wall = time.process_time(), time.perf_counter()
    kernel = compiled.period_kernel(ArmBeamModel(ModelParams())) is not None
    return kernel, time.process_time() - cpu, time.perf_counter() - wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=10.0,
                        help='simulated time [s] of the compiled runs')
    parser.add_argument('--numpy-periods', type=int, default=300,
                        help='periods of each numpy-path run')
    parser.add_argument('--modes', type=int, nargs='+', default=[4, 8, 16, 32])
    parser.add_argument('--full-modes', type=int, nargs='+', default=[4, 8, 16],
                        help='N of the full-model (floating frame + stiffening) runs')
    args = parser.parse_args()
    kernel, start_cpu, start_wall = startup_seconds()
    if kernel:
        print(f'compiled kernel: numba, start-up {start_cpu:.2f} s CPU / {start_wall:.2f} s '
              'wall (import numba + compile or cache load, at the first Plant of a process)')
    else:
        print('compiled kernel: not available (no numba): numpy only')
    periods = round(args.duration * RATE_HZ)
    headline = timed_run(8, periods)

    acc = accuracy(headline.substeps)
    clamped = max(abs(e) for e in acc['clamped_error_vs_analytical'])
    ratio = headline.rtf / TARGET_RTF
    print(f"plant alone, 1 kHz, N = 8 ({'compiled' if headline.compiled else 'numpy'}, CPU "
          f'time): RTF {headline.rtf:.1f}, target >= {TARGET_RTF:g}: {ratio:.3f} of target '
          f"({'met' if ratio >= 1.0 else 'NOT met'}); {headline.us_per_period:.2f} us/period, "
          f'{headline.substeps} RK4 sub-steps')
    print(f"accuracy: coupled f1-3 {', '.join(f'{f:.3f}' for f in acc['coupled_hz'])} Hz, "
          f"error vs N = 32 {', '.join(f'{e:+.1e}' for e in acc['coupled_error_vs_n32'])}; "
          f"RK4 sub-step {', '.join(f'{e:+.0e}' for e in acc['rk4_frequency_error'])}; "
          'clamped modes 1-3 vs analytical '
          f'<= {clamped:.1e}; energy drift {headline.drift:.1e} over {args.duration:g} s')

    print(f"{'N':>3} {'substeps':>9} {'compiled us':>12} {'RTF':>8} {'drift':>9} "
          f"{'numpy us':>10} {'RTF':>7} {'numpy/compiled':>15} {'max |dx|/|x|':>13}")
    paper_us = {}
    for n in args.modes:
        fast = timed_run(n, periods) if kernel else None
        slow = timed_run(n, args.numpy_periods, use_numpy=True)
        if fast is None:
            print(f'{n:>3} {slow.substeps:>9d} {"-":>12} {"-":>8} {"-":>9} '
                  f'{slow.us_per_period:>10.0f} {slow.rtf:>7.2f}')
            continue
        paper_us[n] = fast.us_per_period
        same = timed_run(n, args.numpy_periods)  # the compiled path over the numpy run
        difference = np.abs(same.state - slow.state).max() / np.abs(slow.state).max()
        print(f'{n:>3} {fast.substeps:>9d} {fast.us_per_period:>12.2f} {fast.rtf:>8.1f} '
              f'{fast.drift:>9.1e} {slow.us_per_period:>10.0f} {slow.rtf:>7.2f} '
              f'{slow.us_per_period / fast.us_per_period:>15.0f} {difference:>13.1e}')

    print('full model (floating frame + geometric stiffening):')
    print(f"{'N':>3} {'substeps':>9} {'compiled us':>12} {'RTF':>8} {'drift':>9} "
          f"{'numpy us':>10} {'RTF':>7} {'numpy/compiled':>15} {'max |dx|/|x|':>13} "
          f"{'full/paper':>11}")
    for n in args.full_modes:
        fast = timed_run(n, periods, full=True) if kernel else None
        slow = timed_run(n, args.numpy_periods, use_numpy=True, full=True)
        if fast is None:
            print(f'{n:>3} {slow.substeps:>9d} {"-":>12} {"-":>8} {"-":>9} '
                  f'{slow.us_per_period:>10.0f} {slow.rtf:>7.2f}')
            continue
        same = timed_run(n, args.numpy_periods, full=True)
        difference = np.abs(same.state - slow.state).max() / np.abs(slow.state).max()
        # The paper model's compiled period at this N, from the table above or timed now.
        paper = paper_us[n] if n in paper_us else timed_run(n, periods).us_per_period
        print(f'{n:>3} {fast.substeps:>9d} {fast.us_per_period:>12.2f} {fast.rtf:>8.1f} '
              f'{fast.drift:>9.1e} {slow.us_per_period:>10.0f} {slow.rtf:>7.2f} '
              f'{slow.us_per_period / fast.us_per_period:>15.0f} {difference:>13.1e} '
              f'{fast.us_per_period / paper:>11.2f}')


if __name__ == '__main__':
    main()

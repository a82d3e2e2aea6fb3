"""Real-time factor of the plant alone: fixed step at 1 kHz, N = 4, 8, 16 modes.

For each N the plant runs 10 s from the paper's initial pose with an initial tip deflection of
5 cm, τ = 0 and g = 0 (so the total energy must be conserved), and the script prints the
real-time factor (simulated seconds per CPU second of this process, single BLAS thread: on a
shared machine wall time depends on the other jobs, CPU time much less), the CPU time per
1 ms period, the RK4 sub-steps per period, the ratio of the RTF to that of N = 4, and the
relative energy drift. The drift is checked (< 1e-3) before the timing is reported.

Run: ``python benchmarks/plant.py [--duration 10]``.
"""

from __future__ import annotations

import os

# One BLAS thread: threaded BLAS makes small matrix operations far slower under load.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
import time

import numpy as np

from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant


def run(n_modes: int, duration: float) -> tuple[float, float, int]:
    """Return (CPU seconds, max relative energy drift, sub-steps) of one plant run."""
    model = ArmBeamModel(ModelParams(modes=n_modes, gravity=0.0))
    plant = Plant(model, rate_hz=1000.0, theta0=(2.2, 1.7, 0.2), tip0=0.05)
    e0 = plant.energy()
    zero = np.zeros(3)
    steps = round(duration * plant.rate_hz)
    drift = 0.0
    cpu = 0.0
    for k in range(steps):
        start = time.process_time()
        plant.step(zero)
        cpu += time.process_time() - start
        if k % 100 == 99:
            drift = max(drift, abs(plant.energy() / e0 - 1.0))
    return cpu, drift, plant.integrator.substeps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=10.0, help='simulated time [s]')
    args = parser.parse_args()
    rows = []
    for n in (4, 8, 16):
        wall, drift, substeps = run(n, args.duration)
        if drift > 1e-3:
            msg = f'N = {n}: energy drift {drift:.2e} exceeds 1e-3, timing not reported'
            raise SystemExit(msg)
        rows.append((n, args.duration / wall, 1e6 * wall / (args.duration * 1000), substeps,
                     drift))
    base = rows[0][1]
    print(f'plant alone, fixed step 1 kHz, {args.duration:g} s, tau = 0, g = 0 (CPU time)')
    print(f"{'N':>3} {'RTF':>8} {'us/period':>10} {'substeps':>9} {'RTF/RTF(N=4)':>13} "
          f"{'energy drift':>13}")
    for n, rtf, us, substeps, drift in rows:
        print(f'{n:>3} {rtf:>8.2f} {us:>10.1f} {substeps:>9d} {rtf / base:>13.3f} '
              f'{drift:>13.2e}')


if __name__ == '__main__':
    main()

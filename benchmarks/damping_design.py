"""Design the first-mode gains of ``controller.variant: damping`` for a scenario.

Runs :func:`flexbeam_controller.damping_design.optimise_beam_gains` on the observer's design
model (seeded differential evolution on the linearised sampled loop closed through the
observer, a few minutes) and prints the gains as ``-p`` overrides, with the first-mode pole and
the linear 1 mm settling time before and after. ``--refine N`` then polishes them with up to N
Nelder-Mead evaluations of the nonlinear embedded loop (0.6 s runs of ``flexbeam sil``'s
ClosedLoop with the observer, k3 = 0): cost = the time |u(t,l)| stays below 1 mm + 0.01 ×
peak |u(t,l)| / 4.6 mm, +10 per relative excess of ‖e(0.6 s)‖ over PD + G's, +10 per second
that ‖e‖ of the linear loop through the observer settles within 1 % of ‖e(0)‖ later than
PD + G's (``--start``, ``--refine-duration``, ``--simplex-scale``, ``--peak-weight`` and
``--error-ratio`` set the start, run length, simplex, peak weight and allowed ‖e‖ ratio).
The defaults of
``controller.damping.position_gains`` / ``velocity_gains`` are the paper scenario's output of
``--iterations 40 --refine 160`` (0.278 s → 0.257 s in the nonlinear loop), run before the
1 % penalty existed. Usage::

    PYTHONPATH=... python benchmarks/damping_design.py [-p NAME:=VALUE ...] [--iterations 40]
        [--refine 160]
"""

import argparse
import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np
import scipy.optimize

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_bringup.summary import RunSummary
from flexbeam_controller.controller import Controller
from flexbeam_controller.damping_design import (
    closed_loop_poles,
    linear_response,
    observed_linear_response,
    optimise_beam_gains,
    settling_time,
)
from flexbeam_msgs_py.parameters import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams


def first_mode(poles: np.ndarray) -> complex:
    upper = poles[poles.imag > 5.0]
    return complex(upper[np.argmin(upper.imag)])


def nonlinear_run(overrides: list[str], gains: np.ndarray, duration: float = 0.6) -> RunSummary:
    params = load_parameters(None, [
        *overrides, 'controller.k3:=[0.0, 0.0, 0.0]', 'controller.variant:=damping',
        f'controller.damping.position_gains:={[float(v) for v in gains[:3]]}',
        f'controller.damping.velocity_gains:={[float(v) for v in gains[3:]]}'])
    return ClosedLoop(params).run(duration)


def refine(overrides: list[str], gains: np.ndarray, evaluations: int, duration: float = 0.6,
           scale: float = 0.25, peak_weight: float = 1e-2, error_ratio: float = 1.0,
           ) -> np.ndarray:
    params = load_parameters(None, [*overrides, 'controller.k3:=[0.0, 0.0, 0.0]'])
    e_pd = ClosedLoop(params).run(duration).final_error_rad
    # The 1 % settling time of ‖e‖ (seconds long, beyond the short runs) from the linear loop
    # closed through the observer, which tracks the nonlinear loop's to a few ms.
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    rate = float(params['sim.rate_hz'])

    def error_settling(g: np.ndarray | None) -> float:
        _, err = observed_linear_response(model, params, g, 5.0)
        return settling_time(err, rate, 0.01 * float(err[0]))

    t1_pd = error_settling(None)

    def cost(g: np.ndarray) -> float:
        s = nonlinear_run(overrides, g, duration)
        return (s.tip_settle_time_s + peak_weight * s.max_tip_deflection_m / 4.6e-3
                + (10.0 if s.saturation_count else 0.0)
                + 10.0 * max(0.0, s.final_error_rad / e_pd - error_ratio)
                + 10.0 * max(0.0, error_settling(g) - t1_pd))

    simplex = np.array([gains] + [gains + np.eye(6)[i] * (scale * abs(gains[i]) + 5.0)
                                  for i in range(6)])
    result = scipy.optimize.minimize(cost, gains, method='Nelder-Mead',
                                     options={'maxfev': evaluations,
                                              'initial_simplex': simplex})
    refined: np.ndarray = result.x
    return refined


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('-p', dest='overrides', action='append', default=[])
    parser.add_argument('--iterations', type=int, default=40)
    parser.add_argument('--refine', type=int, default=0, metavar='N')
    parser.add_argument('--refine-duration', type=float, default=0.6, metavar='S')
    parser.add_argument('--simplex-scale', type=float, default=0.25)
    parser.add_argument('--peak-weight', type=float, default=1e-2)
    parser.add_argument('--error-ratio', type=float, default=1.0)
    parser.add_argument('--start', type=float, nargs=6, metavar='K',
                        help='start the refinement here (skips the linear design)')
    args = parser.parse_args()
    params = load_parameters(None, args.overrides)
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    if args.start:
        kq, kv = np.array(args.start[:3]), np.array(args.start[3:])
    else:
        kq, kv = optimise_beam_gains(model, params, max_iterations=args.iterations)
    if args.refine:
        refined = refine(args.overrides, np.concatenate((kq, kv)), args.refine,
                         args.refine_duration, args.simplex_scale, args.peak_weight,
                         args.error_ratio)
        kq, kv = refined[:3], refined[3:]
    rate = float(params['sim.rate_hz'])
    theta0 = np.asarray(params['sim.initial_positions'])
    for label, variant in (('PD + G', []), ('damping', [
            'controller.variant:=damping',
            f'controller.damping.position_gains:={[round(float(v), 2) for v in kq]}',
            f'controller.damping.velocity_gains:={[round(float(v), 3) for v in kv]}'])):
        ctl = Controller(model, load_parameters(None, [*args.overrides, *variant]))
        tip, _ = linear_response(model, ctl, rate, theta0, 3.0)
        print(f'{label:8s} first beam pole {first_mode(closed_loop_poles(model, ctl)):.3f} 1/s, '
              f'linear |u(t,l)| < 1 mm from {settling_time(tip, rate):.3f} s (no observer)')
        if variant:
            print(' '.join(f"-p '{v}'" for v in variant[1:]))


if __name__ == '__main__':
    main()

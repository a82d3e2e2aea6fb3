"""Design the gains of ``controller.variant: damping`` (modes 1 … M) for a scenario.

Two stages, both seeded/deterministic, printing the gains as ``-p`` overrides:

1. :func:`flexbeam_controller.design.beam_gains.optimise_beam_gains` on the observer's design
   model: differential evolution + Nelder-Mead on the linearised sampled loop closed through
   the observer, minimising the time |u(t,l)| stays below 1 mm subject to tracking no worse
   than PD + G (the 1 % settling of ‖e‖ earlier, the final ‖e‖ smaller, the peak |u(t,l)| no
   larger) (``--iterations``, ``--modes``; a few minutes).
2. ``--refine N``: up to N Nelder-Mead evaluations on the loop as it is run: the embedded
   loop of ``flexbeam sil`` (observer online, k3 = 0) for ``--refine-duration`` seconds
   (nonlinear plant and observer, where the first-mode swing and the tip's 1 mm crossing
   happen), continued by the linearised loop through the observer from the run's final plant
   state, held torque and observer error up to 10 s (:func:`observed_loop_state`; the loop is
   near θd by then: this "hybrid" 1 % settling time of ‖e‖ is within 3 ms of a full 10 s
   nonlinear run for PD + G and the old defaults, where the purely linear one is off by up to
   30 ms for two-mode gains). Cost: 1 mm time + ``--peak-weight`` × peak |u(t,l)| / 4.6 mm,
   + 10 per second that the 1 % settling of ‖e‖ exceeds PD + G's minus ``--margin``, + 10 if
   any torque saturates, + 0.2 per relative excess of the peak over ``--peak-limit`` (4.6 mm,
   PD + G's peak).

``--start`` skips stage 1. ``--check`` runs the final gains and PD + G 10 s through the
nonlinear loop and prints the criteria of docs/controller.md. The defaults of
``controller.damping.*`` are the paper scenario's output of the command given in
docs/controller.md. Usage::

    PYTHONPATH=... python benchmarks/damping_design.py [-p NAME:=VALUE ...] [--modes 2]
        [--iterations 60] [--refine 400] [--start K ...] [--check]
"""

import argparse
import os
import time

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np
import scipy.optimize

from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import BeamSource, ClosedLoop
from flexbeam_bringup.summary import SummaryTracker
from flexbeam_controller.controller import Controller, design_beam_gain
from flexbeam_controller.design.beam_gains import (
    observed_loop_map,
    observed_loop_state,
    optimise_beam_gains,
)
from flexbeam_controller.design.poles import closed_loop_poles, loop_response, settling_time
from flexbeam_msgs_py.params.schema import Parameters, load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams

NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'


class TracedLoop(ClosedLoop):
    """The embedded loop keeping ‖θ − θd‖ and |u(t,l)| of every sample."""

    python_loop = True

    def __init__(self, params: Parameters, beam_source: BeamSource = 'observer') -> None:
        super().__init__(params, beam_source)
        self.error: list[float] = []
        self.tip: list[float] = []

    def _sample(self, k: int, recorder: Recorder | None, tracker: SummaryTracker) -> None:
        super()._sample(k, recorder, tracker)
        x = self.plant.state
        self.error.append(float(np.linalg.norm(x[:3] - self.controller.theta_d)))
        self.tip.append(abs(self.plant_model.tip_deflection(x[3:self.plant_model.n_dof])))


def gain_overrides(modes: int, gains: np.ndarray | None) -> list[str]:
    """``-p`` overrides of the damping variant (k3 = 0), or PD + G for ``gains`` None."""
    if gains is None:
        return [NO_K3]
    half = 3 * modes
    return [NO_K3, 'controller.variant:=damping', f'controller.damping.modes:={modes}',
            f'controller.damping.position_gains:={[round(float(v), 3) for v in gains[:half]]}',
            f'controller.damping.velocity_gains:={[round(float(v), 3) for v in gains[half:]]}']


def criteria(tip: np.ndarray, error: np.ndarray, rate: float) -> dict[str, float]:
    """Return the figures of docs/controller.md from |u(t_k,l)| [m] and ‖e(t_k)‖ [rad]."""
    return {'tip_settle_s': settling_time(tip, rate),
            'error_settle_1pct_s': settling_time(error, rate, 0.01 * float(error[0])),
            'final_error_rad': float(error[-1]), 'peak_tip_mm': 1e3 * float(np.max(tip)),
            'error_integral_rad_s': float(np.sum(error)) / rate}


def hybrid_run(overrides: list[str], modes: int, gains: np.ndarray | None,
               nonlinear_duration: float, total: float = 10.0) -> tuple[dict[str, float], int]:
    """Nonlinear embedded loop, then its linearised continuation; criteria and saturations."""
    params = load_parameters(None, [*overrides, *gain_overrides(modes, gains)])
    loop = TracedLoop(params)
    summary = loop.run(nonlinear_duration)
    model = loop.controller.model
    rate = float(params['sim.rate_hz'])
    est = loop.estimate
    assert est is not None
    x_hat = np.concatenate((est.theta, est.q, est.dtheta, est.dq))
    ctl = loop.controller
    gain = None if gains is None else design_beam_gain(model, params)
    zmap, _ = observed_loop_map(model, params, gain)
    z = observed_loop_state(model, ctl.theta_d, loop.plant.state, loop.held, x_hat,
                            ctl.gravity_torque(ctl.theta_d),
                            ctl.washout_state if gain is not None and ctl.washout_gain else None)
    tip, err = loop_response(model, zmap, z, round((total - nonlinear_duration) * rate) + 1)
    return (criteria(np.concatenate((loop.tip, tip[1:])),
                     np.concatenate((loop.error, err[1:])), rate), summary.saturation_count)


def refine(overrides: list[str], modes: int, gains: np.ndarray, evaluations: int,
           duration: float, margin: float, peak_weight: float,
           peak_limit: float = 4.6) -> np.ndarray:
    """Nelder-Mead on the hybrid run's cost (module docstring) from ``gains``."""
    pd, _ = hybrid_run(overrides, modes, None, duration)
    target = pd['error_settle_1pct_s'] - margin
    best = [np.inf]

    def cost(g: np.ndarray) -> float:
        c, saturated = hybrid_run(overrides, modes, g, duration)
        value = (c['tip_settle_s'] + peak_weight * c['peak_tip_mm'] / 4.6
                 + (10.0 if saturated else 0.0)
                 + 10.0 * max(0.0, c['error_settle_1pct_s'] - target)
                 + 0.2 * max(0.0, c['peak_tip_mm'] / peak_limit - 1.0))
        if value < best[0]:
            best[0] = value
            print(f'{time.strftime("%H:%M:%S")} cost {value:.4f} {c} '
                  f'{",".join(f"{v:.3f}" for v in g)}', flush=True)
        return value

    # Relative steps on set gains, absolute ones on zero gains (a mode not fed back yet).
    position = np.arange(gains.size) < 3 * modes
    steps = 0.3 * np.abs(gains) + np.where(gains == 0.0, np.where(position, 100.0, 5.0), 5.0)
    simplex = np.vstack((gains, gains + np.diag(steps)))
    result = scipy.optimize.minimize(cost, gains, method='Nelder-Mead',
                                     options={'maxfev': evaluations, 'initial_simplex': simplex,
                                              'xatol': 1e-2, 'fatol': 1e-5})
    refined: np.ndarray = result.x
    return refined


def check(overrides: list[str], modes: int, gains: np.ndarray) -> None:
    """Print the criteria of 10 s nonlinear runs of PD + G and of the gains."""
    for label, g in (('PD + G', None), ('damping', gains)):
        params = load_parameters(None, [*overrides, *gain_overrides(modes, g)])
        loop = TracedLoop(params)
        summary = loop.run(10.0)
        c = criteria(np.array(loop.tip), np.array(loop.error), float(params['sim.rate_hz']))
        print(f'{label:8s} 10 s nonlinear: ' + ', '.join(f'{k} {v:.4g}' for k, v in c.items())
              + f', saturated {summary.saturation_count}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('-p', dest='overrides', action='append', default=[])
    parser.add_argument('--modes', type=int, default=2)
    parser.add_argument('--iterations', type=int, default=60)
    parser.add_argument('--refine', type=int, default=0, metavar='N')
    parser.add_argument('--refine-duration', type=float, default=1.0, metavar='S')
    parser.add_argument('--margin', type=float, default=0.01, metavar='S')
    parser.add_argument('--peak-weight', type=float, default=1e-3)
    parser.add_argument('--peak-limit', type=float, default=4.6, metavar='MM')
    parser.add_argument('--start', type=float, nargs='+', metavar='K',
                        help='start the refinement here (6 M values: position gains mode by '
                             'mode, then velocity gains; skips stage 1)')
    parser.add_argument('--check', action='store_true')
    args = parser.parse_args()
    params = load_parameters(None, [*args.overrides, NO_K3])
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    if args.start:
        gains = np.array(args.start)
        if gains.size != 6 * args.modes:
            parser.error(f'--start needs {6 * args.modes} values for --modes {args.modes}')
    else:
        kq, kv = optimise_beam_gains(model, params, modes=args.modes,
                                     max_iterations=args.iterations)
        gains = np.concatenate((kq, kv))
    if args.refine:
        gains = refine(args.overrides, args.modes, gains, args.refine, args.refine_duration,
                       args.margin, args.peak_weight, args.peak_limit)
    overrides = gain_overrides(args.modes, gains)
    for label, extra in (('PD + G', [NO_K3]), ('damping', overrides)):
        p = load_parameters(None, [*args.overrides, *extra])
        gain = design_beam_gain(model, p) if label == 'damping' else None
        poles = closed_loop_poles(model, Controller(model, p))
        beam = poles[poles.imag > 5.0]
        tip, err = loop_response(model, *observed_loop_map(model, p, gain), 10_000)
        c = criteria(tip, err, float(p['sim.rate_hz']))
        print(f'{label:8s} first two beam poles {beam[np.argsort(beam.imag)][:2].round(2)} 1/s, '
              f'slowest rigid {poles[np.abs(poles.imag) < 5.0][0].real:.3f} 1/s; linear loop '
              f'through the observer: ' + ', '.join(f'{k} {v:.4g}' for k, v in c.items()))
    print(' '.join(f"-p '{v}'" for v in overrides[1:]))
    if args.check:
        check(args.overrides, args.modes, gains)


if __name__ == '__main__':
    main()

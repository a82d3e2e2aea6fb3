"""Design the first-mode gains of ``controller.variant: damping`` for a scenario.

Runs :func:`flexbeam_controller.damping_design.optimise_beam_gains` on the observer's design
model (seeded differential evolution on the linearised sampled loop closed through the
observer, a few minutes) and prints the gains as ``-p`` overrides, with the first-mode pole and
the linear 1 mm settling time before and after. The defaults of
``controller.damping.position_gains`` / ``velocity_gains`` are this script's output for the
paper scenario. Usage::

    PYTHONPATH=... python benchmarks/damping_design.py [-p NAME:=VALUE ...] [--iterations 40]
"""

import argparse
import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np

from flexbeam_controller.controller import Controller
from flexbeam_controller.damping_design import (
    closed_loop_poles,
    linear_response,
    optimise_beam_gains,
    settling_time,
)
from flexbeam_msgs_py.parameters import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams


def first_mode(poles: np.ndarray) -> complex:
    upper = poles[poles.imag > 5.0]
    return complex(upper[np.argmin(upper.imag)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('-p', dest='overrides', action='append', default=[])
    parser.add_argument('--iterations', type=int, default=40)
    args = parser.parse_args()
    params = load_parameters(None, args.overrides)
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    kq, kv = optimise_beam_gains(model, params, max_iterations=args.iterations)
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

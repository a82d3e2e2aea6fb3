"""How far the paper's loop drifts from `flexbeam sil` when the command comes periods late.

The embedded runner (and the node loop in lockstep, or paced with ``sim.command_lag`` 1) holds
the controller's answer to the state at t_k from t_k+1 on. A paced node loop with a larger lag
may hold it from up to t_k+L. This study runs the same cores (plant, observer, controller of
the paper params file) with the answer to t_k held from t_k+d, for d = 1 … ``--lags``, and
prints the largest |θ − θ of d = 1| over the run and at its end. Usage::

    python benchmarks/command_lag.py [--duration 6.4] [--lags 4] [-p NAME:=VALUE ...]
"""

import argparse
from collections import deque

import numpy as np

from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant


def run(params: object, delay: int, steps: int) -> np.ndarray:
    """θ at every period of a loop whose command for t_k is held from t_k+delay; (steps, 3)."""
    plant_model = ArmBeamModel(ModelParams.from_parameters(params))
    design = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    plant = Plant.from_parameters(params, plant_model)
    observer, controller = Observer(design, params), Controller(design, params)
    held = np.zeros(3)  # sim.no_command_torque: zero
    answers: deque[np.ndarray] = deque()
    last_effort: np.ndarray | None = None
    thetas = np.empty((steps, 3))
    for k in range(steps):
        if len(answers) >= delay:
            held = answers.popleft()  # the answer to the state at t_(k - delay)
        t, theta, dtheta = plant.measurement()
        thetas[k] = theta
        estimate = observer.update(t, theta, dtheta, held)
        used = held if last_effort is None else last_effort
        last_effort = held
        answers.append(controller.torque(estimate, theta, dtheta, t=t, estimate_torque=used))
        plant.step(held)
    return thetas


def main() -> None:
    """Run the study and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=6.4, help='simulated s')
    parser.add_argument('--lags', type=int, default=4, help='largest delay d [periods]')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME:=VALUE')
    args = parser.parse_args()
    params = load_parameters(None, args.overrides)
    steps = round(args.duration * float(params['sim.rate_hz']))
    reference = run(params, 1, steps)
    print(f"{args.duration} s simulated; d = 1 is flexbeam sil's timing")
    print('d [periods]  max |Δθ| [rad]  |Δθ| at the end [rad]')
    for delay in range(2, args.lags + 1):
        diff = np.abs(run(params, delay, steps) - reference)
        print(f'{delay:11d}  {diff.max():14.3e}  {diff[-1].max():20.3e}')


if __name__ == '__main__':
    main()

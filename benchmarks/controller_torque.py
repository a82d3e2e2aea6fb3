"""CPU time of ``Controller.torque`` and ``Controller.load_sensitivity`` per call (issue 7).

Feeds each control law the states and estimates of a short ``flexbeam sil`` run (paper
scenario, observer online), so every branch sees realistic values, and prints the median CPU
time per call (``time.process_time`` over batches of calls, median of the batches) for: J =
∂F̂/∂τ by the controller (one solve with the unit torques as right-hand sides) against the
reference of four acceleration + root-load evaluations (how it was computed before), and the
whole ``torque`` call of each law. Usage::

    PYTHONPATH=... python benchmarks/controller_torque.py [--samples 300] [--batches 15]
"""

import argparse
from collections.abc import Callable
import os
import time
from typing import Any

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.params.schema import load_parameters

#: (label, overrides): the laws whose torque call is timed.
LAWS = (
    ('eq. 51 filtered 2 Hz (default)', []),
    ('eq. 51 raw, algebraic loop solved', ['controller.k3_filter_hz:=0.0']),
    ('damping variant (k3 = 0)', ['controller.variant:=damping',
                                  'controller.k3:=[0.0, 0.0, 0.0]']),
    ('physical preset, matched gravity', ['model.preset:=physical',
                                          'controller.gravity:=matched']),
)


def four_evaluations(ctl: Controller, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """J by unit torques through ``accelerations`` and ``root_loads`` (the reference)."""
    m = ctl.model
    x = m.state(theta, q)
    zero, dq = np.zeros(3), np.zeros(m.n_modes)

    def load(tau: np.ndarray) -> np.ndarray:
        ddth, ddq = m.accelerations(theta, q, zero, dq, tau)
        moment, shear = m.root_loads(x, ddth, ddq)
        return np.asarray(m.F(theta, moment / m.EI, shear / m.EI))

    base = load(zero)
    return np.stack([load(unit) - base for unit in np.eye(3)], axis=1)


def per_call_us(call: Callable[[int], Any], samples: int, batches: int) -> float:
    """Median over batches of the CPU time per call [µs]."""
    times = []
    for _ in range(batches):
        start = time.process_time()
        for k in range(samples):
            call(k)
        times.append((time.process_time() - start) / samples)
    return 1e6 * float(np.median(times))


def recorded_inputs(overrides: list[str], samples: int) -> tuple[ClosedLoop, list[Any]]:
    """Run a loop and keep (estimate, θ, θ̇, t, τ_est) of its first ``samples`` periods."""
    loop = ClosedLoop(load_parameters(None, overrides))
    rows: list[Any] = []
    original = loop.controller.torque

    def spy(estimate: Any, theta: Any, dtheta: Any, t: Any = None,
            estimate_torque: Any = None) -> np.ndarray:
        rows.append((estimate, np.array(theta), np.array(dtheta), t,
                     None if estimate_torque is None else np.array(estimate_torque)))
        return original(estimate, theta, dtheta, t=t, estimate_torque=estimate_torque)

    loop.controller.torque = spy  # type: ignore[method-assign]
    loop.python_loop = True  # the spy sees every period
    loop.run(samples / float(loop.params['sim.rate_hz']))
    return loop, rows[:samples]


def time_law(label: str, overrides: list[str], samples: int, batches: int) -> None:
    """Print the µs per call of ``torque`` (and of J for the raw law) on recorded inputs."""
    loop, rows = recorded_inputs(overrides, samples)
    model, params = loop.controller.model, loop.params
    if label.startswith('eq. 51 raw'):
        ctl = Controller(model, params)
        old = per_call_us(lambda k: four_evaluations(ctl, rows[k][1], rows[k][0].q),
                          samples, batches)
        new = per_call_us(lambda k: ctl.load_sensitivity(rows[k][1], rows[k][0].q),
                          samples, batches)
        print(f'load_sensitivity: {new:.1f} µs per call, four evaluations {old:.1f} µs '
              f'(ratio {old / new:.2f})')
    # A fresh controller per batch: the k3 filter sees each run's samples once, in order.
    fresh = [Controller(model, params) for _ in range(batches)]
    counter = iter(range(samples * batches))

    def call(k: int) -> Any:
        est, theta, dtheta, t, tau_est = rows[k]
        return fresh[next(counter) // samples].torque(est, theta, dtheta, t=t,
                                                      estimate_torque=tau_est)

    print(f'torque, {label}: {per_call_us(call, samples, batches):.1f} µs per call')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--samples', type=int, default=300)
    parser.add_argument('--batches', type=int, default=15)
    args = parser.parse_args()
    for label, overrides in LAWS:
        time_law(label, overrides, args.samples, args.batches)


if __name__ == '__main__':
    main()

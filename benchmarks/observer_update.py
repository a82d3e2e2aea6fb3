"""Cost of one `Observer.update` against the 1 kHz sample period.

Run: ``python benchmarks/observer_update.py [--updates K]``. For the paper variant, the
injected variant and an observer model with the floating-frame and stiffening terms on (whose
Jacobian is taken by differences of ``accelerations``), it prints the CPU time per update and
its ratio to the 1 ms period of ``sim.rate_hz = 1000`` (< 1: the observer keeps up with the
plant's samples), and the ratio of the differenced Jacobian to the model's exact one on the
paper model. CPU time (``time.process_time``), because wall time on a shared machine depends
on the load.
"""

import os

# One BLAS thread: threaded BLAS makes the small matrix operations far slower under load.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from collections.abc import Callable
import time

import numpy as np

from flexbeam_msgs_py.parameters import load_parameters
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

PERIOD_S = 1e-3
CASES = {
    'paper': [],
    'injected': ['observer.variant:=injected'],
    'physical observer model': ['observer.model.preset:=physical'],
}


def _observer(overrides: list[str]) -> Observer:
    params = load_parameters(None, overrides)
    return Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')), params)


def _cpu_per_call(function: Callable[[int], object], calls: int) -> float:
    start = time.process_time()
    for k in range(calls):
        function(k)
    return (time.process_time() - start) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--updates', type=int, default=2000, help='updates per case')
    args = parser.parse_args()
    theta = np.array([2.2, 1.7, 0.2])
    dtheta = np.array([0.1, -0.2, 0.3])
    tau = np.array([10.0, 5.0, 1.0])
    for name, overrides in CASES.items():
        observer = _observer(overrides)
        observer.update(0.0, theta, dtheta, tau)
        cost = _cpu_per_call(
            lambda k, o=observer: o.update((k + 1) * PERIOD_S, theta, dtheta, tau),
            args.updates,
        )
        print(
            f'{name:>24}: {1e3 * cost:7.3f} ms per update, {cost / PERIOD_S:6.3f} of the '
            f'1 kHz period'
        )
    observer = _observer([])
    x = observer.model.state(theta + 0.05, dtheta=dtheta)
    exact = _cpu_per_call(lambda _k: observer._jacobian(x, theta, dtheta, tau), args.updates)
    differenced = _cpu_per_call(
        lambda _k: observer._jacobian_by_differences(x, theta, dtheta, tau), args.updates // 4
    )
    print(f'Jacobian by differences / exact (paper model): {differenced / exact:.1f}')


if __name__ == '__main__':
    main()

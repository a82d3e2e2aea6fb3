"""Measurement noise: what the injected variant's speed costs (beyond the paper).

The arm rests at θd with τ = G(θd) (the plant stays at x_eq exactly, weightless beam), and the
observer, started at the true state, sees θ + 1e-4 rad and θ̇ + 1e-3 rad/s of white noise at
1 kHz. RMS of the estimate errors over the last 2 of 3 s.
"""

import numpy as np
from observer_scenario import parameters
import pytest

from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

NOISE_THETA = 1e-4  # rad
NOISE_RATE = 1e-3  # rad/s


def _noise_rms(*overrides: str) -> tuple[float, np.ndarray]:
    params = parameters(*overrides, 'observer.initial_offset:=[0, 0, 0]')
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    observer = Observer(model, params)
    theta_d = observer.config.design_positions
    tau = model.G(theta_d)
    rng = np.random.default_rng(0)
    rows = []
    for k in range(3000):
        estimate = observer.update(k * 1e-3, theta_d + NOISE_THETA * rng.normal(size=3),
                                   NOISE_RATE * rng.normal(size=3), tau)
        if k >= 1000:
            # The truth is at rest with u = 0 and zero root loads.
            rows.append((np.linalg.norm(estimate.theta - theta_d), estimate.tip_deflection,
                         estimate.root_shear))
    rms = np.sqrt(np.mean(np.square(rows), axis=0))
    return observer.error_poles().slowest_decay_rate, rms


@pytest.fixture(scope='module')
def noise() -> dict[str, tuple[float, np.ndarray]]:
    return {
        'paper': _noise_rms(),
        'injected': _noise_rms('observer.variant:=injected'),
        'injected r=1e-2': _noise_rms('observer.variant:=injected',
                                      'observer.injected_measurement_weight:=1e-2'),
        'injected r=1': _noise_rms('observer.variant:=injected',
                                   'observer.injected_measurement_weight:=1'),
    }


def test_injected_default_amplifies_noise_in_the_beam_estimate(noise: dict) -> None:
    # Measured RMS (θ̂ [rad], û(l) [m], EI û'''(0) [N]): paper 4.1e-5, 7.5e-6, 1.05e-2;
    # injected (r = 1e-4) 2.3e-5, 5.4e-5, 6.5e-2: 7× the paper's tip noise and 6× its shear
    # noise, for 18× the slowest decay rate (2.39 against 0.131 1/s).
    paper, injected = noise['paper'][1], noise['injected'][1]
    assert injected[1] > 4.0 * paper[1]
    assert injected[2] > 4.0 * paper[2]


def test_a_larger_measurement_weight_trades_speed_for_noise(noise: dict) -> None:
    # r = 1e-2: slowest decay 1.63 1/s (still 12× the paper's), tip noise 7.9e-6 m (the
    # paper's), shear noise 3.1e-2 N (3×); r = 1: 1.14 1/s, 7.5e-6 m, 2.2e-2 N.
    rate, rms = noise['injected r=1e-2']
    paper_rate, paper = noise['paper']
    assert rate > 10.0 * paper_rate
    assert rms[1] < 1.5 * paper[1]
    assert rms[2] < noise['injected'][1][2]
    slower, quieter = noise['injected r=1']
    assert paper_rate < slower < rate
    assert quieter[2] < rms[2]

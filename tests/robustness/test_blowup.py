"""Blow-up detection on a joint-driven oscillator whose energy balance is known exactly."""

import math

import numpy as np
import pytest

from flexbeam_msgs_py.errors import FlexbeamError
from flexbeam_sim.blowup import BlowupMonitor, PlantBlowupError

M, K = 2.0, 50.0  # inertia [kg m²], stiffness [N m/rad]
W = math.sqrt(K / M)
H = 1e-3


def energy(x: np.ndarray) -> float:
    return 0.5 * M * x[1] ** 2 + 0.5 * K * x[0] ** 2


def exact_step(x: np.ndarray, tau: float, h: float) -> np.ndarray:
    """M θ̈ + K θ = τ with τ held: the exact solution around the shifted rest point τ/K."""
    rest = tau / K
    a, b = x[0] - rest, x[1] / W
    c, s = math.cos(W * h), math.sin(W * h)
    return np.array([rest + a * c + b * s, W * (-a * s + b * c)])


def euler_step(x: np.ndarray, tau: float, h: float) -> np.ndarray:
    """Explicit Euler: gains energy by the factor 1 + (ωh)² per step."""
    return x + h * np.array([x[1], (tau - K * x[0]) / M])


def test_a_driven_conservative_system_never_trips():
    monitor = BlowupMonitor(energy, n_joints=1, energy_every=1)
    x = np.array([0.1, 0.0])
    monitor.start(0.0, x)
    for k in range(5000):
        tau = 3.0 * math.sin(7.0 * k * H) + 1.0  # pumps energy in and out
        x = exact_step(x, tau, H)
        monitor.check((k + 1) * H, x, [tau])
    # The work τ·Δθ with τ held is exact, so the balance closes to round-off.
    assert energy(x) - energy(np.array([0.1, 0.0])) == pytest.approx(monitor.work, abs=1e-9)


def test_a_damped_system_loses_energy_and_never_trips():
    monitor = BlowupMonitor(energy, n_joints=1, energy_every=1)
    x = np.array([0.2, 0.0])
    monitor.start(0.0, x)
    energies = [energy(x)]
    for k in range(3000):
        x = exact_step(x, 0.0, H)
        x[1] *= 0.999  # dissipation only removes energy
        monitor.check((k + 1) * H, x, [0.0])  # raises if the balance E − E(0) − W ≤ 0 fails
        energies.append(energy(x))
    # The loss the monitor's balance sees (no torque, W = 0): E falls at every step, and by
    # about e^{−3} in 3 s (the kinetic half of E loses 0.2 % per step).
    assert monitor.work == 0.0
    assert np.all(np.diff(energies) <= 0.0)
    assert energies[-1] < 0.1 * energies[0]


def test_energy_created_by_an_unstable_integrator_stops_the_plant_early():
    monitor = BlowupMonitor(energy, n_joints=1, rtol=0.05, atol=1e-3, energy_every=10)
    x = np.array([0.1, 0.0])
    monitor.start(0.0, x)
    h = 0.02  # (ωh)² = 0.01: energy grows 1 % per step without any input

    def run_until_stopped() -> None:
        nonlocal x
        for k in range(10000):
            x = euler_step(x, 0.0, h)
            monitor.check((k + 1) * h, x, [0.0])

    with pytest.raises(PlantBlowupError, match='energy grew') as info:
        run_until_stopped()
    assert isinstance(info.value, FlexbeamError)
    assert np.all(np.isfinite(x))  # caught long before overflow
    assert energy(x) < 2.0 * energy(np.array([0.1, 0.0]))


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_a_non_finite_state_stops_the_plant_with_the_entries_named(bad):
    monitor = BlowupMonitor(energy, n_joints=1)
    monitor.start(0.0, [0.1, 0.0])
    with pytest.raises(PlantBlowupError, match=r'entries \[1\] are not finite'):
        monitor.check(H, [0.1, bad], [0.0])
    with pytest.raises(PlantBlowupError, match='not finite'):
        BlowupMonitor(energy, n_joints=1).start(0.0, [bad, 0.0])


def test_an_overflowing_energy_is_reported_as_a_blowup():
    monitor = BlowupMonitor(energy, n_joints=1, energy_every=1)
    monitor.start(0.0, [0.1, 0.0])
    with pytest.raises(PlantBlowupError, match='energy grew'):
        monitor.check(H, [0.1, 1e200], [0.0])  # ½ M θ̇² overflows to inf

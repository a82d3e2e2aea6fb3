"""Plant runs and observer replays shared by the observer tests.

The plant is driven by PD + gravity compensation computed from the TRUE state (the paper's
controller is somebody else's; the observer's convergence does not depend on who closes the
loop). The plant does not depend on the observer, so one plant run is replayed through several
observers (paper / injected / printed / position-only).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant


def parameters(*overrides: str) -> Mapping[str, Any]:
    return load_parameters(None, list(overrides))


@dataclass(frozen=True)
class PlantRecord:
    """Samples t_k, true states x_k, the torque applied from t_k on, and the plant model."""

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    model: ArmBeamModel


def simulate_plant(params: Mapping[str, Any], duration: float,
                   rate_hz: float | None = None) -> PlantRecord:
    """Paper scenario: θ(0) = (2.2, 1.7, 0.2), PD + G on the true state towards θd."""
    model = ArmBeamModel(ModelParams.from_parameters(params))
    rate = float(params['sim.rate_hz']) if rate_hz is None else rate_hz
    plant = Plant(model, rate_hz=rate, theta0=params['sim.initial_positions'])
    k1 = np.array(params['controller.k1'])
    k2 = np.array(params['controller.k2'])
    target = np.array(params['controller.target_positions'])
    steps = round(duration * rate)
    ts, xs, taus = [], [], []
    for _ in range(steps + 1):
        t, theta, dtheta = plant.measurement()
        tau = -k1 * (theta - target) - k2 * dtheta + model.G(theta)
        ts.append(t)
        xs.append(plant.state.copy())
        taus.append(tau)
        plant.step(tau)
    return PlantRecord(np.array(ts), np.array(xs), np.array(taus), model)


@dataclass(frozen=True)
class ObserverRecord:
    """Error signals e = x − x̂ of one observer replay (all in the observer's N)."""

    t: np.ndarray
    theta: np.ndarray      # ‖θ̃‖ [rad]
    dtheta: np.ndarray     # ‖dθ̃/dt‖ [rad/s]
    field: np.ndarray      # ‖ũ(t,·)‖ = (∫ ũ² dr)^½ [m^{3/2}]
    tip: np.ndarray        # |ũ(t, l)| [m]
    moment: np.ndarray     # |EI ũ''(t, 0)| [N m] (force summation, both sides)
    shear: np.ndarray      # |EI ũ'''(t, 0)| [N]
    energy: np.ndarray     # Ea of eq. 35 [J]
    error: np.ndarray      # full error state e_k
    estimates: Sequence[Any]


def replay(observer: Observer, record: PlantRecord, *, velocity: bool = True,
           keep_estimates: bool = False) -> ObserverRecord:
    """Feed the plant's samples to the observer; the plant and observer share N."""
    model = record.model
    n = model.n_dof
    rows, errors, estimates = [], [], []
    previous_tau = record.tau[0]
    for t, x, tau in zip(record.t, record.x, record.tau, strict=True):
        estimate = observer.update(t, x[:3], x[n:n + 3] if velocity else None, tau)
        # The plant's truth uses the torque held over the interval ending at t, as the estimate.
        ddth, ddq = model.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], previous_tau)
        moment, shear = model.root_loads(x, ddth, ddq)
        previous_tau = tau
        e = x - estimate.state
        rows.append((
            np.linalg.norm(e[:3]), np.linalg.norm(e[n:n + 3]),
            math.sqrt(model.l) * np.linalg.norm(e[3:n]),  # ∫0^l u² dr = l Σ q² (orthonormal φ)
            abs(model.tip_deflection(e[3:n])), abs(moment - estimate.root_moment),
            abs(shear - estimate.root_shear), observer.error_energy(x),
        ))
        errors.append(e)
        if keep_estimates:
            estimates.append(estimate)
    a = np.array(rows)
    return ObserverRecord(record.t, *a.T, error=np.array(errors), estimates=estimates)


def settling_time(t: np.ndarray, signal: np.ndarray, fraction: float,
                  reference: float) -> float:
    """First time after which signal stays ≤ fraction·reference (inf if never)."""
    above = np.nonzero(signal > fraction * reference)[0]
    if above.size == 0:
        return float(t[0])
    if above[-1] + 1 >= t.size:
        return math.inf
    return float(t[above[-1] + 1])


def decay_rate(t: np.ndarray, signal: np.ndarray, t0: float, t1: float) -> float:
    """Least-squares slope of −ln(signal) over [t0, t1] [1/s]."""
    window = (t >= t0) & (t <= t1)
    slope = np.polyfit(t[window], np.log(signal[window]), 1)[0]
    return float(-slope)

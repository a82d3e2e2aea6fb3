"""Measurement and actuation faults between the plant and the loop: what a real robot adds.

`FaultPipeline` inserts them once per control period h = 1/sim.rate_hz, each a ``faults.*``
parameter, off by default: θ noise, encoder quantisation and θ̇ noise or backward difference at
the sensor (steps 1-3), measurement delay and burst drops on the bus (4-5), torque delay and
saturation at the drive (6-7); the table is docs/robustness.md, "Faults between the plant and
the loop". Each random source has its own stream from ``faults.seed``; with every fault off the
values pass through bit for bit.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FaultParams:
    """Fault settings in SI units, the ``faults.*`` parameters; see the module docstring."""

    seed: int = 0
    position_noise_std: FloatArray = field(default_factory=lambda: np.zeros(3))
    velocity_noise_std: FloatArray = field(default_factory=lambda: np.zeros(3))
    encoder_counts_per_rev: int = 0
    velocity_from_difference: bool = False
    measurement_delay_periods: int = 0
    drop_probability: float = 0.0
    drop_burst_length: int = 1
    torque_delay_periods: int = 0
    actuator_torque_limits: FloatArray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> FaultParams:
        """Read the ``faults.<field>`` parameters (validated by the schema; lists as arrays)."""
        given = {f.name: params[f'faults.{f.name}'] for f in fields(cls)}
        values: dict[str, Any] = {name: np.asarray(value, dtype=np.float64)
                                  if isinstance(value, tuple | list) else value
                                  for name, value in given.items()}
        return cls(**values)

    @property
    def measurement_faults_on(self) -> bool:
        """True when any sensor or fieldbus fault changes the JointState samples."""
        return bool(np.any(self.position_noise_std > 0) or np.any(self.velocity_noise_std > 0)
                    or self.encoder_counts_per_rev > 0 or self.velocity_from_difference
                    or self.measurement_delay_periods > 0 or self.drop_probability > 0)

    @property
    def actuation_faults_on(self) -> bool:
        """True when the torque is delayed or saturated."""
        return self.torque_delay_periods > 0 or bool(np.any(self.actuator_torque_limits > 0))


@dataclass(frozen=True)
class JointSample:
    """One JointState sample as the loop receives it: stamped when sampled, θ, θ̇, τ applied."""

    t: float
    position: FloatArray
    velocity: FloatArray
    effort: FloatArray


class MeasurementFaults:
    """Sensor and fieldbus faults (steps 1-5 of the module docstring) at control period h [s]."""

    def __init__(self, params: FaultParams, period: float) -> None:
        self._params = params
        self._period = period
        pos_seed, vel_seed, drop_seed = np.random.SeedSequence(params.seed).spawn(3)
        self._pos_rng = np.random.default_rng(pos_seed)
        self._vel_rng = np.random.default_rng(vel_seed)
        self._drop_rng = np.random.default_rng(drop_seed)
        counts = params.encoder_counts_per_rev
        self._resolution = 2.0 * math.pi / counts if counts > 0 else 0.0
        self._previous_position: FloatArray | None = None
        self._in_flight: deque[JointSample] = deque()
        self._burst_left = 0
        self.dropped = 0
        """Number of samples lost on the fieldbus so far."""

    def sample(
        self, t: float, theta: ArrayLike, dtheta: ArrayLike, effort: ArrayLike
    ) -> JointSample | None:
        """Sample the true state at t [s]; return the sample delivered this period, if any.

        θ [rad], θ̇ [rad/s] true, ``effort`` [N m] applied over the period that ended at t. Returns
        the sample taken ``measurement_delay_periods`` ago, or None (delay line filling, lost).
        """
        p = self._params
        position = np.array(theta, dtype=np.float64)
        if np.any(p.position_noise_std > 0):
            noise = self._pos_rng.standard_normal(position.shape)
            position = position + p.position_noise_std * noise
        if self._resolution > 0.0:
            position = np.round(position / self._resolution) * self._resolution
        if p.velocity_from_difference:
            previous = self._previous_position
            velocity = (np.zeros_like(position) if previous is None
                        else (position - previous) / self._period)
            self._previous_position = position
        else:
            velocity = np.array(dtheta, dtype=np.float64)
        if np.any(p.velocity_noise_std > 0):
            noise = self._vel_rng.standard_normal(velocity.shape)
            velocity = velocity + p.velocity_noise_std * noise
        self._in_flight.append(
            JointSample(float(t), position, velocity, np.array(effort, dtype=np.float64)))
        if len(self._in_flight) <= p.measurement_delay_periods:
            return None
        delivered = self._in_flight.popleft()
        if self._lost():
            self.dropped += 1
            return None
        return delivered

    def _lost(self) -> bool:
        """Advance the burst-loss process by one period; True when this message is lost."""
        p = self._params
        starts = p.drop_probability > 0.0 and self._drop_rng.random() < p.drop_probability
        if self._burst_left == 0 and starts:
            self._burst_left = p.drop_burst_length
        if self._burst_left > 0:
            self._burst_left -= 1
            return True
        return False


class ActuationFaults:
    """Actuator faults (steps 6-7 of the module docstring)."""

    def __init__(self, params: FaultParams) -> None:
        limits = params.actuator_torque_limits
        self._limits = np.where(limits > 0, limits, np.inf)
        self._delay = params.torque_delay_periods
        self._queue: deque[FloatArray] = deque()
        self.saturated = 0
        """Number of periods in which the actuator limit clipped at least one joint."""

    def apply(self, tau: ArrayLike) -> FloatArray:
        """Return the torque the motors apply this period for the command τ [N m]."""
        command = np.array(tau, dtype=np.float64)
        self._queue.append(command)
        if len(self._queue) <= self._delay:
            return np.zeros_like(command)
        applied = self._queue.popleft()
        if np.any(np.abs(applied) > self._limits):
            self.saturated += 1
            applied = np.clip(applied, -self._limits, self._limits)
        return applied


class FaultPipeline:
    """Measurement and actuation faults of one simulated robot at control period h = 1/sim.rate_hz.

    Once per period: ``faults.measurement.sample(t, θ, θ̇, τ_applied)`` (None: nothing delivered),
    then ``plant.step(faults.actuation.apply(τ_command))``.
    """

    def __init__(self, params: FaultParams, period: float) -> None:
        self.params = params
        self.measurement = MeasurementFaults(params, period)
        self.actuation = ActuationFaults(params)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> FaultPipeline:
        """Build the pipeline from the ``faults.*`` and ``sim.rate_hz`` parameters."""
        return cls(FaultParams.from_parameters(params), 1.0 / float(params['sim.rate_hz']))


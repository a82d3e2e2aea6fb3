"""The observer's output at one sample time: θ̂, dθ̂/dt, the beam field û(t, r) and root loads."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexbeam_sim.model import ArmBeamModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Estimate:
    """
    State estimate of the observer (eqs. 22-25) at time t.

    Attributes
    ----------
    t : float
        Sample time [s].
    theta, dtheta : numpy.ndarray
        θ̂ [rad] and dθ̂/dt [rad/s], shape (3,).
    q, dq : numpy.ndarray
        Modal coordinates q̂ [m] and their rates [m/s] of û(t, r) = Σ φ_j(r/l) q̂_j, shape (N,).
    ddtheta, ddq : numpy.ndarray
        θ̂̈ [rad/s²] (3,) and q̂̈ [m/s²] (N,) from eqs. 23-24 at t, with the measured θ, θ̇ of
        this sample and the torque held over the interval ending at t (as the plant truth).
    root_moment : float
        EI û''(t, 0) [N m], by force summation over the observer's beam (model notes 5.3).
    root_shear : float
        EI û'''(t, 0) [N], by force summation.
    joint_load : numpy.ndarray
        F̂ = F(θ, û''(0), û'''(0)) (A16-A18) at the measured θ [N m], shape (3,).
    velocity_estimated : bool
        True when the sample had no velocity and θ̇ came from the velocity filter.
    model : ArmBeamModel
        The observer's model, for field evaluation.
    """

    t: float
    theta: FloatArray
    dtheta: FloatArray
    q: FloatArray
    dq: FloatArray
    ddtheta: FloatArray
    ddq: FloatArray
    root_moment: float
    root_shear: float
    joint_load: FloatArray
    velocity_estimated: bool
    model: ArmBeamModel = field(repr=False, compare=False)

    @classmethod
    def from_trusted(cls, **fields: Any) -> Estimate:
        """Build from all fields without the frozen dataclass's per-field ``__setattr__``.

        The observer's hot path (≈ 3 µs of a ≈ 20 µs compiled update), for values the observer has
        computed itself; the same object as ``Estimate(**fields)``.
        """
        estimate = object.__new__(cls)
        estimate.__dict__.update(fields)
        return estimate

    @property
    def state(self) -> FloatArray:
        """Observer state x̂ = [θ̂, q̂, dθ̂/dt, q̂̇] in the model's layout."""
        return np.concatenate((self.theta, self.q, self.dtheta, self.dq))

    @property
    def tip_deflection(self) -> float:
        """Tip deflection û(t, l) [m]."""
        return self.model.tip_deflection(self.q)

    def deflection(self, r: ArrayLike) -> FloatArray:
        """Return û(t, r) [m] at abscissae r ∈ [0, l] [m]."""
        return self.model.deflection(self.q, np.atleast_1d(np.asarray(r, dtype=float)))

    def deflection_rate(self, r: ArrayLike) -> FloatArray:
        """Return ∂û/∂t(t, r) [m/s] at abscissae r ∈ [0, l] [m]."""
        return self.model.deflection(self.dq, np.atleast_1d(np.asarray(r, dtype=float)))


@dataclass(frozen=True, eq=False)
class BatchEstimates:
    """
    Estimates of `Observer.update_many` at K samples, the beam at the flagged ones.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape (K,).
    theta, dtheta : numpy.ndarray
        θ̂ [rad] and dθ̂/dt [rad/s] after each sample, shape (K, 3).
    field_index : numpy.ndarray
        Indices of the samples flagged in ``field_mask`` (ascending), shape (M,).
    q, dq : numpy.ndarray
        q̂ [m] and q̂̇ [m/s] at those samples, shape (M, N).
    root_moment, root_shear : numpy.ndarray
        EI û''(t, 0) [N m] and EI û'''(t, 0) [N] at those samples (force summation, as
        `Estimate`; 0 at a restart sample), shape (M,).
    """

    t: FloatArray
    theta: FloatArray
    dtheta: FloatArray
    field_index: NDArray[np.intp]
    q: FloatArray
    dq: FloatArray
    root_moment: FloatArray
    root_shear: FloatArray

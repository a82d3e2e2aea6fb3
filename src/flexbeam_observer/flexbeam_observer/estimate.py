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
    """State estimate of the observer (eqs. 22-25) at time ``t`` [s].

    θ̂ [rad], dθ̂/dt [rad/s]; q̂ [m], q̂̇ [m/s] of û(t, r) = Σ φ_j(r/l) q̂_j; θ̂̈, q̂̈ of eqs. 23-24 at
    t; EI û''(t, 0) [N m], EI û'''(t, 0) [N] by force summation; F̂ (A16-A18) [N m];
    ``velocity_estimated``: θ̇ came from the velocity filter.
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
        """Build from all fields without the frozen dataclass's ``__setattr__`` (the hot path)."""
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
    """Estimates of `Observer.update_many` at K samples: t, θ̂, dθ̂/dt (K, ·) after each sample.

    At the M samples ``field_index`` of ``field_mask``: q̂, q̂̇ (M, N) and the root loads (M,) as
    in `Estimate` (0 at a restart sample).
    """

    t: FloatArray
    theta: FloatArray
    dtheta: FloatArray
    field_index: NDArray[np.intp]
    q: FloatArray
    dq: FloatArray
    root_moment: FloatArray
    root_shear: FloatArray

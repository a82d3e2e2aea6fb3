"""Linearisation of the arm + beam model about an equilibrium (for poles and frequencies)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]


def linearise(model: ArmBeamModel, x_eq: FloatArray, tau_eq: FloatArray,
              rel_step: float = 1e-6) -> tuple[FloatArray, FloatArray]:
    """
    Jacobians A = ∂ẋ/∂x and B = ∂ẋ/∂τ of ``model.rhs`` at (x_eq, τ_eq), central differences.

    τ_eq [N m] is e.g. G(θ) for a static pose; the step of component k is ``rel_step``
    · max(1, |x_k|) (|τ_k| for B). The right-hand side is smooth (trigonometric in θ,
    polynomial in q, q̇), so the differences are accurate to O(step²) ≈ 1e-12 relative.
    """
    x_eq = np.asarray(x_eq, dtype=np.float64)
    tau_eq = np.asarray(tau_eq, dtype=np.float64)
    a = _central(lambda x: model.rhs(x, tau_eq), x_eq, x_eq.size, rel_step)
    b = _central(lambda tau: model.rhs(x_eq, tau), tau_eq, x_eq.size, rel_step)
    return a, b


def _central(f: Callable[[FloatArray], FloatArray], v: FloatArray, rows: int,
             rel_step: float) -> FloatArray:
    # Column k: (f(v + s e_k) − f(v − s e_k)) / 2s, s = rel_step · max(1, |v_k|).
    jac = np.empty((rows, v.size))
    for k in range(v.size):
        step = rel_step * max(1.0, abs(v[k]))
        dv = np.zeros(v.size)
        dv[k] = step
        jac[:, k] = (f(v + dv) - f(v - dv)) / (2.0 * step)
    return jac

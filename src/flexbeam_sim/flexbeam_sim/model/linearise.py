"""Linearisation of the arm + beam model about an equilibrium (for poles and frequencies)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]


def linearise(model: ArmBeamModel, x_eq: FloatArray, tau_eq: FloatArray,
              rel_step: float = 1e-6) -> tuple[FloatArray, FloatArray]:
    """
    Jacobians A = ∂ẋ/∂x and B = ∂ẋ/∂τ of ``model.rhs`` at (x_eq, τ_eq), central differences.

    Parameters
    ----------
    model : ArmBeamModel
        The model.
    x_eq : numpy.ndarray
        State [θ, q, θ̇, q̇] to linearise about, shape (2(3+N),).
    tau_eq : numpy.ndarray
        Joint torques there [N m], shape (3,) (e.g. G(θ) for a static pose).
    rel_step : float
        Difference step relative to max(1, |x_k|) (and to max(1, |τ_k|) for B).

    Returns
    -------
    tuple of numpy.ndarray
        A, shape (2(3+N), 2(3+N)), and B, shape (2(3+N), 3).

    Notes
    -----
    The right-hand side is smooth (trigonometric in θ, polynomial in q, q̇), so central
    differences are accurate to O(step²) ≈ 1e-12 relative.
    """
    x_eq = np.asarray(x_eq, dtype=np.float64)
    tau_eq = np.asarray(tau_eq, dtype=np.float64)
    n = x_eq.size
    a = np.empty((n, n))
    for k in range(n):
        step = rel_step * max(1.0, abs(x_eq[k]))
        dx = np.zeros(n)
        dx[k] = step
        a[:, k] = (model.rhs(x_eq + dx, tau_eq) - model.rhs(x_eq - dx, tau_eq)) / (2.0 * step)
    b = np.empty((n, 3))
    for k in range(3):
        step = rel_step * max(1.0, abs(tau_eq[k]))
        dt = np.zeros(3)
        dt[k] = step
        b[:, k] = (model.rhs(x_eq, tau_eq + dt) - model.rhs(x_eq, tau_eq - dt)) / (2.0 * step)
    return a, b

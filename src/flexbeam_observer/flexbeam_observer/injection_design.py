r"""Gains of the ``injected`` observer variant (beyond the paper; docs/observer.md).

The paper's observer (eq. 23) injects θ̂ − θ, θ̂̇ − θ̇ into the joint equations only, so the beam
errors decay only through the coupling (mode 8 of the paper scenario at ≈ 0.13 1/s). The
variant adds L (y − ŷ), y = (θ, θ̇), to every state: L = P Hᵀ R⁻¹ with P the stabilising
solution of (A + αI) P + P (A + αI)ᵀ − P Hᵀ R⁻¹ H P + B Bᵀ = 0 on the error system of all modes,
so every pole of A − L H has real part below −α.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_are

FloatArray = NDArray[np.float64]


def design_injection_gain(
    error_matrix: FloatArray,
    output_matrix: FloatArray,
    noise_input: FloatArray,
    decay_rate: float,
    measurement_weight: float,
) -> FloatArray:
    """Return the LQE output-injection gain L (n, m): every eigenvalue of A − L H below −α.

    A = ``error_matrix`` [1/s] (kp, kd in it), H = ``output_matrix`` (θ̃, dθ̃/dt), Q = B Bᵀ of
    ``noise_input``, α = ``decay_rate`` [1/s], R = r I. ValueError without a stabilising solution
    (a mode not detectable from θ, θ̇ decays slower than α) or if the guarantee is missed.
    """
    n = error_matrix.shape[0]
    shifted = error_matrix + decay_rate * np.eye(n)
    weight = np.eye(output_matrix.shape[0]) * measurement_weight
    try:
        riccati = solve_continuous_are(
            shifted.T, output_matrix.T, noise_input @ noise_input.T, weight
        )
    except (np.linalg.LinAlgError, ValueError) as err:
        msg = f'no injection gain with decay rate {decay_rate} 1/s: {err}'
        raise ValueError(msg) from None
    gain = np.asarray(riccati @ output_matrix.T / measurement_weight, dtype=float)
    slowest = float(np.max(np.linalg.eigvals(error_matrix - gain @ output_matrix).real))
    if not slowest < -decay_rate:
        msg = (
            f'injection design missed its decay rate: slowest pole {slowest:.4g} 1/s, '
            f'required < {-decay_rate:.4g} 1/s'
        )
        raise ValueError(msg)
    return gain

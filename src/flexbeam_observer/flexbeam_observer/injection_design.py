r"""Gains of the ``injected`` observer variant (beyond the paper).

The paper's observer (eq. 23, corrected sign) injects the joint errors θ̂ − θ and θ̂̇ − θ̇ only
into the joint equations. The beam errors ũ then decay only through their coupling with the
joints, and the decay rate of beam mode j falls with j (mode 8 of the paper scenario decays at
about 0.13 1/s): the convergence is asymptotic, not exponential.

The ``injected`` variant adds a Luenberger output injection ``L (y − ŷ)`` with the measured
y = (θ, θ̇) to every state of the observer, beam coordinates included, on top of the paper's
kp, kd. L is a Kalman-Bucy (LQE) gain with a prescribed degree of stability α, computed on the
linearised error system of the observer's own discretisation, all modes included:

.. math::

    (A + \alpha I) P + P (A + \alpha I)^T - P H^T R^{-1} H P + B B^T = 0,
    \qquad L = P H^T R^{-1}.

The stabilising solution makes ``A + αI − L H`` Hurwitz, so every pole of the error system
``A − L H`` has real part below −α: the decay rate α is guaranteed for all modes of the
model, none is destabilised. Designing on the lowest modes only was tried and rejected: the
extra joint damping then *slows* the untargeted high modes (mode 8 from 0.13 to 0.08-0.10 1/s,
see docs/observer.md).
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
    """Return the LQE output-injection gain L (n, m) with a guaranteed decay rate.

    ``error_matrix`` A (n, n) [1/s]: the observer error system ė = A e linearised at the design
    point (arm at rest at θd), the paper's kp, kd injection already in it. ``output_matrix`` H
    (m, n): the measured error outputs (θ̃, dθ̃/dt). ``noise_input`` B (n, k): how unit-intensity
    disturbance forces enter the error state (M⁻¹ in the acceleration rows), Q = B Bᵀ.
    ``decay_rate`` α ≥ 0 [1/s] and ``measurement_weight`` r (R = r I; smaller = larger gains).
    Every eigenvalue of A − L H then has real part < −α; ValueError if the Riccati equation has
    no stabilising solution (a mode not detectable from θ, θ̇ that decays slower than α) or the
    result misses the guarantee.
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

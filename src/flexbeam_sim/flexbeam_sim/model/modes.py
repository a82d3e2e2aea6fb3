"""Clamped-free (cantilever) Euler–Bernoulli modes in the numerically stable form.

The assumed modes φ_j(x), x = r/l ∈ [0, 1], of the semi-discretisation u(t, r) = Σ φ_j(r/l) q_j(t)
(model notes 5.1-5.2) satisfy φ(0) = φ'(0) = 0, φ''(1) = φ'''(1) = 0 and ∫0^1 φ_i φ_j dx = δ_ij.
Their eigenvalues β_j solve 1 + cos β cosh β = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

FloatArray = NDArray[np.float64]

# Gauss-Legendre nodes per mode for the modal integrals: the integrands oscillate with
# wavenumber ≤ 2β_N ≈ 2πN, so a fixed number of nodes per mode keeps them exact to round-off.
_GAUSS_NODES_PER_MODE = 16
_GAUSS_NODES_MIN = 96


@functools.cache
def _unit_gauss_legendre(n_nodes: int) -> tuple[FloatArray, FloatArray]:
    # numpy's leggauss is most of a model's construction and its result depends on the node
    # count only: computed once per count, shared read-only.
    nodes, weights = np.polynomial.legendre.leggauss(n_nodes)
    unit = 0.5 * (nodes + 1.0), 0.5 * weights
    for array in unit:
        array.flags.writeable = False
    return unit


def _frequency_equation(beta: float) -> float:
    # 1 + cos β cosh β = 0 divided by cosh β, written with e^{-β} so it stays O(1) for any β.
    e = np.exp(-beta)
    return float(np.cos(beta) + 2.0 * e / (1.0 + e * e))


def cantilever_betas(n_modes: int) -> FloatArray:
    """
    Return the first N eigenvalues β_1 … β_N of the clamped-free beam (β_j l in the paper).

    Roots of cos β + 2e^{-β}/(1 + e^{-2β}) = 0, which is 1 + cos β cosh β = 0 divided by
    cosh β, bracketed in (j − ½)π ± 0.5 (model notes 5.2).
    """
    betas = np.empty(n_modes)
    for j in range(n_modes):
        centre = (j + 0.5) * np.pi
        betas[j] = brentq(_frequency_equation, centre - 0.5, centre + 0.5, xtol=1e-15,
                          rtol=1e-15)
    return betas


@dataclass(frozen=True)
class CantileverModes:
    r"""
    The first N clamped-free modes φ_j(x) and their modal integrals.

    .. math::

        φ^{(k)}(x) = β^k [A e^{-β(1-x)} + (-1)^k B e^{-βx} + \mathrm{trig}_k(βx)]

    with trig_0 = −cos + σ sin, trig_1 = sin + σ cos, trig_2 = cos − σ sin,
    trig_3 = −sin − σ cos (period 4 in k). This form has no cancellation of large cosh/sinh
    terms, so it is accurate for any mode number (model notes 5.2). Fields: β_j and σ_j, A_j,
    B_j of this form.
    """

    beta: FloatArray
    sigma: FloatArray
    a_coef: FloatArray
    b_coef: FloatArray

    @classmethod
    def first(cls, n_modes: int) -> CantileverModes:
        """Build the first ``n_modes`` (N ≥ 1) modes."""
        if n_modes < 1:
            msg = f'n_modes must be >= 1, got {n_modes}'
            raise ValueError(msg)
        beta = cantilever_betas(n_modes)
        e = np.exp(-beta)
        den = 1.0 - e * e + 2.0 * np.sin(beta) * e
        sigma = (1.0 + e * e + 2.0 * np.cos(beta) * e) / den
        a_coef = (np.sin(beta) - np.cos(beta) - e) / den
        b_coef = 0.5 * (1.0 + sigma)
        return cls(beta=beta, sigma=sigma, a_coef=a_coef, b_coef=b_coef)

    @property
    def n(self) -> int:
        """Number N of modes."""
        return int(self.beta.size)

    def shape(self, x: NDArray[np.float64] | float, derivative: int = 0) -> FloatArray:
        """Return φ_j^{(k)}(x_p), shape (P, N), at x = r/l ∈ [0, 1] (P = 1 for a scalar), k ≤ 4."""
        if not 0 <= derivative <= 4:
            msg = f'derivative must be 0..4, got {derivative}'
            raise ValueError(msg)
        xs = np.atleast_1d(np.asarray(x, dtype=np.float64))[:, None]
        bx = self.beta * xs
        s, c = np.sin(bx), np.cos(bx)
        trig = (
            -c + self.sigma * s,
            s + self.sigma * c,
            c - self.sigma * s,
            -s - self.sigma * c,
        )[derivative % 4]
        sign = -1.0 if derivative % 2 else 1.0
        hyper = self.a_coef * np.exp(-self.beta * (1.0 - xs)) + sign * self.b_coef * np.exp(-bx)
        result: FloatArray = self.beta**derivative * (hyper + trig)
        return result

    def gauss_legendre(self) -> tuple[FloatArray, FloatArray]:
        """
        Return Gauss–Legendre nodes and weights on [0, 1] exact for the modal integrands.

        Read-only: shared by every `CantileverModes` with the same node count.
        """
        return _unit_gauss_legendre(max(_GAUSS_NODES_MIN, _GAUSS_NODES_PER_MODE * self.n))

    def integral(self) -> FloatArray:
        """Return ∫0^1 φ_j dx = 2σ_j/β_j (closed form), shape (N,)."""
        result: FloatArray = 2.0 * self.sigma / self.beta
        return result

    def first_moment(self) -> FloatArray:
        """Return ∫0^1 x φ_j dx = 2/β_j² (closed form), shape (N,)."""
        result: FloatArray = 2.0 / self.beta**2
        return result

    def slope_gram(self, weight: str) -> FloatArray:
        """
        Weighted Gram matrix of the mode slopes, ∫0^1 w(x) φ_i'(x) φ_j'(x) dx.

        ``weight`` '1-x' gives the geometric-stiffening matrix H0/ρ, '(1-x^2)/2' (½(1 − x²))
        H1/(ρ l) (model notes 5.1).
        """
        nodes, weights = self.gauss_legendre()
        if weight == '1-x':
            w = 1.0 - nodes
        elif weight == '(1-x^2)/2':
            w = 0.5 * (1.0 - nodes**2)
        else:
            msg = f"weight must be '1-x' or '(1-x^2)/2', got {weight!r}"
            raise ValueError(msg)
        d1 = self.shape(nodes, 1)
        gram: FloatArray = (d1 * (weights * w)[:, None]).T @ d1
        return gram

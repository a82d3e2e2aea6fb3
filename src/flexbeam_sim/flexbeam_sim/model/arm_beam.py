r"""The arm + beam model: Lagrangian (Galerkin) equations of motion and the paper's terms.

Planar three-link arm in a vertical plane (gravity −g Ŷ) holding a uniform Euler–Bernoulli beam
clamped at the end of link 3, semi-discretised with N clamped-free assumed modes,
u(t, r) = Σ_j φ_j(r/l) q_j(t). State ``x = [θ(3), q(N), θ̇(3), q̇(N)]`` with θ1 the angle of link 1
from the horizontal and θ2, θ3 relative joint angles [rad], q [m].

The equations are those of the Lagrangian of model notes 5.1,

.. math::

    M(x) \ddot x + \dot M \dot x - ½ ∂_x(\dot x^T M \dot x) + ∂_x U = [τ; -D \dot q],

regrouped so that the paper's terms of eq. (11) and Appendix A appear:

.. math::

    [M(θ) + M_t(θ)] θ̈ + M_{θq}(θ) q̈ + C(θ,θ̇)θ̇ + f(θ,q̇)θ̇
        + (\dot{\tilde α}·θ̇)(m_0 \tilde α + S_1 1) + G(θ) = τ,
    M_{θq}^T θ̈ + m_q q̈ + (\dot{\tilde α}·θ̇) p + K q = 0,

the discretised (11)-(12) with F by force summation. Extra terms (beam weight, floating frame,
geometric stiffening, modal damping) are switched by ``ModelParams`` (model notes 4.4, 12).

References
----------
.. [1] Dynamic modeling and infinite-dimensional observer-based control for manipulation of
   flexible beam by a multi-link robot, Complex & Intelligent Systems 9:3249-3260 (2023).
"""

from __future__ import annotations

import cmath
from collections.abc import Sequence
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from flexbeam_sim.model.modes import CantileverModes
from flexbeam_sim.model.params import ModelParams

FloatArray = NDArray[np.float64]
# Arrays that may be complex, for complex-step differentiation of M(x) and U(x) in the tests.
Array = NDArray[Any]

_ONES = np.ones(3)


def _sym(a: Array, b: Array) -> Array:
    """Return a bᵀ + b aᵀ."""
    ab = np.outer(a, b)
    result: Array = ab + ab.T
    return result


class _Trig:
    """Sines and cosines of θ2, θ3, θ2+θ3 and of the absolute angles φ1, φ2, φ3 (scalars)."""

    __slots__ = ('c2', 'c3', 'c23', 'cphi', 'phi_c', 'phi_s', 's2', 's3', 's23', 'sphi')

    def __init__(self, theta: Array | Sequence[float]) -> None:
        # Python scalars: a 3×3 block is cheaper in scalar arithmetic than in numpy calls.
        t1, t2, t3 = theta.tolist() if isinstance(theta, np.ndarray) else theta
        sin, cos = (cmath.sin, cmath.cos) if isinstance(t1 + t2 + t3, complex) else (math.sin,
                                                                                    math.cos)
        a1, a2, a3 = t1, t1 + t2, t1 + t2 + t3
        self.s2, self.s3, self.s23 = sin(t2), sin(t3), sin(t2 + t3)
        self.c2, self.c3, self.c23 = cos(t2), cos(t3), cos(t2 + t3)
        self.phi_s = (sin(a1), sin(a2), sin(a3))
        self.phi_c = (cos(a1), cos(a2), cos(a3))
        self.sphi, self.cphi = self.phi_s[2], self.phi_c[2]


def _sym3(e: Sequence[Any]) -> Array:
    """Symmetric 3×3 matrix from its entries (11, 12, 13, 22, 23, 33)."""
    return np.array([[e[0], e[1], e[2]], [e[1], e[3], e[4]], [e[2], e[4], e[5]]])


def _solve_sym3(e: Sequence[float], r: Sequence[float]) -> tuple[float, float, float]:
    """Solve S x = r for a symmetric positive definite 3×3 S by its adjugate."""
    a, b, c, d, ee, f = e
    k11, k12, k13 = d * f - ee * ee, c * ee - b * f, b * ee - c * d
    k22, k23, k33 = a * f - c * c, b * c - a * ee, a * d - b * b
    inv_det = 1.0 / (a * k11 + b * k12 + c * k13)
    r1, r2, r3 = r
    return ((k11 * r1 + k12 * r2 + k13 * r3) * inv_det,
            (k12 * r1 + k22 * r2 + k23 * r3) * inv_det,
            (k13 * r1 + k23 * r2 + k33 * r3) * inv_det)


class KernelConstants(NamedTuple):
    """
    What the compiled kernels read of an `ArmBeamModel` (`ArmBeamModel.kernel_constants`).

    ``scalars`` (19): L1, L2, L3, L2g, L3g [m]; m2, m3 [kg]; ρK [kg/m]; l [m]; g [m/s²];
    m0 = ρK l [kg]; S1 = ½ρK l² [kg m]; J = ⅓ρK l³ [kg m²]; m_q [kg]; p·p/m_q [kg], p·h/m_q
    [kg m], h·h/m_q [kg m²] (what the modes take from m0, S1, J in the Schur complement of
    M_qq = m_q I); S' = L3 l + ½ l² [m²] (Appendix A's C); EI [N m²]. ``mu`` (6): μ11, μ12,
    μ13, μ22, μ23, μ33 [kg m²], the links' inertia in absolute angles, A_kl = μ_kl cos(φ_k −
    φ_l), M_links = TᵀAT (φ = Tθ). ``mu1`` (3): first moments along e(φ_k) [kg m], G_k =
    g Σ_{i≥k} μ1_i cos φ_i. The switches of ``ModelParams``; p_j [kg], h_j [kg m], K_j [N/m],
    modal damping D_j [kg/s] (0 undamped); H0, H1 (N×N) [kg/m], [kg] (stiffening).
    """

    scalars: FloatArray
    mu: FloatArray
    mu1: FloatArray
    beam_weight: bool
    floating_frame: bool
    geometric_stiffening: bool
    p: FloatArray
    h: FloatArray
    K: FloatArray
    damping: FloatArray
    H0: FloatArray
    H1: FloatArray


class ArmBeamModel:
    """
    Three-link arm + clamped flexible beam, assumed-modes Lagrangian model of ``params``.

    N = ``n_modes`` clamped-free modes φ_j (``modes``), 3 + N = ``n_dof`` coordinates. Beam
    constants about the clamp: m0 = ρK l [kg], S1 = ½ρK l² [kg m], J = ⅓ρK l³ [kg m²];
    p_j = ρK ∫φ_j dr [kg], h_j = ρK ∫ r φ_j dr [kg m]; modal mass m_q = ρK l (M_qq = m_q I);
    K_j = EI β_j⁴/l³ [N/m]; ``omega_clamped`` ω_j = √(K_j/m_q) [rad/s]; stiffening matrices
    H0 = ρK ∫(1−x)φ_i'φ_j' dx [kg/m], H1 = ρK l ∫½(1−x²)φ_i'φ_j' dx [kg].
    """

    def __init__(self, params: ModelParams) -> None:
        self.params = params
        n = params.modes
        self.n_modes = n
        self.n_dof = 3 + n
        self.n_state = 2 * self.n_dof
        self.modes = CantileverModes.first(n)
        rho, ell, ei = params.linear_density, params.beam_length, params.flexural_rigidity
        self.rho, self.l, self.EI, self.g = rho, ell, ei, params.gravity
        self.L1, self.L2, self.L3 = params.link_lengths
        self.L1g, self.L2g, self.L3g = params.com_distances
        self.m1, self.m2, self.m3 = params.masses

        self.m0 = rho * ell
        self.S1 = 0.5 * rho * ell**2
        self.J = rho * ell**3 / 3.0
        self.m_q = rho * ell
        self.p = rho * ell * self.modes.integral()
        self.h = rho * ell**2 * self.modes.first_moment()
        self.K = ei * self.modes.beta**4 / ell**3
        self.omega_clamped = np.sqrt(self.K / self.m_q)
        self.damping = 2.0 * params.damping_ratio * self.omega_clamped * self.m_q
        self.H0 = rho * self.modes.slope_gram('1-x')
        self.H1 = rho * ell * self.modes.slope_gram('(1-x^2)/2')
        # Mode-derivative root curvature and shear per unit q: φ''(0) = 2β², φ'''(0) = −2σβ³.
        self.curvature_modal = 2.0 * self.modes.beta**2 / ell**2
        self.shear_modal = -2.0 * self.modes.sigma * self.modes.beta**3 / ell**3

        # Links as point masses on the chain: point i = Σ_k c_ik e(φ_k).
        m = np.array(params.masses)
        chain = np.array([[self.L1g, 0.0, 0.0],
                          [self.L1, self.L2g, 0.0],
                          [self.L1, self.L2, self.L3g]])
        mu = (chain.T * m) @ chain + np.diag(params.inertias)
        self._mu_s = (mu[0, 0], mu[0, 1], mu[0, 2], mu[1, 1], mu[1, 2], mu[2, 2])
        self._mu1_s = tuple((m @ chain).tolist())
        # Schur-complement constants of the paper form: M_θq M_θqᵀ / m_q with M_θq = α̃pᵀ + 1hᵀ.
        self._pp = float(self.p @ self.p) / self.m_q
        self._ph = float(self.p @ self.h) / self.m_q
        self._hh = float(self.h @ self.h) / self.m_q
        self._S_rigid = self.L3 * ell + 0.5 * ell**2
        self._extras = params.floating_frame or params.geometric_stiffening
        self._damped = params.damping_ratio > 0.0

    def kernel_constants(self) -> KernelConstants:
        """Return the constants of this model that the compiled kernels read."""
        params = self.params
        scalars = np.array([self.L1, self.L2, self.L3, self.L2g, self.L3g, self.m2, self.m3,
                            self.rho, self.l, self.g, self.m0, self.S1, self.J, self.m_q,
                            self._pp, self._ph, self._hh, self._S_rigid, self.EI], dtype=float)
        damping = self.damping if self._damped else np.zeros(self.n_modes)
        return KernelConstants(scalars, np.array(self._mu_s, dtype=float),
                               np.array(self._mu1_s, dtype=float), bool(params.beam_weight),
                               bool(params.floating_frame), bool(params.geometric_stiffening),
                               self.p.copy(), self.h.copy(), self.K.copy(),
                               np.array(damping, dtype=float), self.H0.copy(), self.H1.copy())

    # ----------------------------------------------------------------------------- kinematics

    def alpha_tilde(self, theta: Array) -> Array:
        """
        Transverse clamp velocity per unit θ̇, A_n = α̃(θ)·θ̇ (model notes 2).

        α̃ = [L1 cos(θ2+θ3) + L2 cos θ3 + L3, L2 cos θ3 + L3, L3] [m] at θ [rad].
        """
        return self._alpha(_Trig(theta))

    def beta(self, theta: Array) -> Array:
        """
        Axial clamp velocity per unit θ̇, A_e = β(θ)·θ̇.

        β = [L1 sin(θ2+θ3) + L2 sin θ3, L2 sin θ3, 0] [m].
        """
        return self._beta(_Trig(theta))

    def alpha_tilde_dot(self, theta: Array, dtheta: Array) -> Array:
        """Return dα̃/dt at θ, θ̇ [m/s], shape (3,)."""
        return self._alpha_dot(_Trig(theta), dtheta)

    def W(self, theta: Array) -> Array:
        """
        Skew matrix with W(θ)θ̇ = dα̃/dt − ∇_θ(α̃·θ̇) (Appendix A, A22).

        W = [[0, −a, −a−b], [a, 0, −b], [a+b, b, 0]], a = L1 sin(θ2+θ3), b = L2 sin θ3 [m].
        """
        return self._W(_Trig(theta))

    def _alpha_s(self, tr: _Trig) -> tuple[Any, Any, Any]:
        a3 = self.L3
        a2 = self.L2 * tr.c3 + a3
        return self.L1 * tr.c23 + a2, a2, a3

    def _beta_s(self, tr: _Trig) -> tuple[Any, Any, Any]:
        b2 = self.L2 * tr.s3
        return self.L1 * tr.s23 + b2, b2, 0.0 * b2

    def _alpha(self, tr: _Trig) -> Array:
        return np.array(self._alpha_s(tr))

    def _beta(self, tr: _Trig) -> Array:
        return np.array(self._beta_s(tr))

    def _alpha_dot_s(self, tr: _Trig, dth: Sequence[Any] | Array) -> tuple[Any, Any]:
        # dα̃/dt; its third component is 0.
        a2 = -self.L2 * tr.s3 * dth[2]
        return -self.L1 * tr.s23 * (dth[1] + dth[2]) + a2, a2

    def _alpha_dot(self, tr: _Trig, dth: Array) -> Array:
        a1, a2 = self._alpha_dot_s(tr, dth)
        return np.array([a1, a2, 0.0 * a1])

    def _beta_dot(self, tr: _Trig, dth: Array) -> Array:
        b2 = self.L2 * tr.c3 * dth[2]
        b1 = self.L1 * tr.c23 * (dth[1] + dth[2]) + b2
        return np.array([b1, b2, 0.0 * b1])

    def _W(self, tr: _Trig) -> Array:
        a = self.L1 * tr.s23
        b = self.L2 * tr.s3
        z = 0.0 * a
        return np.array([[z, -a, -a - b], [a, z, -b], [a + b, b, z]])

    def _W_times_s(self, tr: _Trig, v: Sequence[Any]) -> tuple[Any, Any, Any]:
        # W(θ) v without forming W.
        a = self.L1 * tr.s23
        b = self.L2 * tr.s3
        return -a * v[1] - (a + b) * v[2], a * v[0] - b * v[2], (a + b) * v[0] + b * v[1]

    # ----------------------------------------------------------------------------- paper terms

    def M(self, theta: Array) -> Array:
        """
        Return the paper's inertia matrix M(θ) [kg m²] (A1-A6, A5 corrected: cos θ3).

        The links' inertia plus the clamp's axial-motion term ρK l ββᵀ; the beam's transverse
        inertia is M_t (hidden in F in eq. 11).
        """
        return self._M_paper(_Trig(theta))

    def _joint_mass_s(self, tr: _Trig, al: Sequence[Any] | Array, be: Sequence[Any] | Array,
                      c_aa: Any, c_a1: Any, c_11: Any, c_b1: Any = 0.0, c_ab: Any = 0.0,
                      c_bb: Any = 0.0) -> tuple[Any, ...]:
        # Entries (11, 12, 13, 22, 23, 33) of M_links + m0 ββᵀ + c_aa α̃α̃ᵀ + c_a1 (α̃1ᵀ + 1α̃ᵀ)
        # + c_11 11ᵀ + c_b1 (β1ᵀ + 1βᵀ) + c_ab (α̃βᵀ + βα̃ᵀ) + c_bb ββᵀ.
        # Links: absolute-angle inertia A_kl = μ_kl cos(φ_k − φ_l); with φ = Tθ (T lower
        # triangular ones) M_links = TᵀAT, i.e. (M_links)_ij = Σ_{k≥i, l≥j} A_kl.
        mu = self._mu_s
        a11, a22, a33 = mu[0], mu[3], mu[5]
        a12, a13, a23 = mu[1] * tr.c2, mu[2] * tr.c23, mu[4] * tr.c3
        l33 = a33
        l23 = a23 + a33
        l22 = a22 + 2.0 * a23 + a33
        l13 = a13 + l23
        l12 = a12 + a13 + l22
        l11 = a11 + 2.0 * (a12 + a13) + l22
        x1, x2, x3 = al
        b1, b2, b3 = be
        cbb = self.m0 + c_bb
        return (l11 + cbb * b1 * b1 + c_aa * x1 * x1 + 2.0 * (c_a1 * x1 + c_b1 * b1
                                                             + c_ab * x1 * b1) + c_11,
                l12 + cbb * b1 * b2 + c_aa * x1 * x2 + c_a1 * (x1 + x2) + c_b1 * (b1 + b2)
                + c_ab * (x1 * b2 + b1 * x2) + c_11,
                l13 + cbb * b1 * b3 + c_aa * x1 * x3 + c_a1 * (x1 + x3) + c_b1 * (b1 + b3)
                + c_ab * (x1 * b3 + b1 * x3) + c_11,
                l22 + cbb * b2 * b2 + c_aa * x2 * x2 + 2.0 * (c_a1 * x2 + c_b1 * b2
                                                             + c_ab * x2 * b2) + c_11,
                l23 + cbb * b2 * b3 + c_aa * x2 * x3 + c_a1 * (x2 + x3) + c_b1 * (b2 + b3)
                + c_ab * (x2 * b3 + b2 * x3) + c_11,
                l33 + cbb * b3 * b3 + c_aa * x3 * x3 + 2.0 * (c_a1 * x3 + c_b1 * b3
                                                             + c_ab * x3 * b3) + c_11)

    def _M_paper(self, tr: _Trig) -> Array:
        return _sym3(self._joint_mass_s(tr, self._alpha_s(tr), self._beta_s(tr), 0.0, 0.0, 0.0))

    def M_t(self, theta: Array) -> Array:
        """Rigid transverse inertia of the beam, M_t = m0 α̃α̃ᵀ + S1(α̃1ᵀ + 1α̃ᵀ) + J 11ᵀ [kg m²]."""
        return self._M_t(self._alpha(_Trig(theta)))

    def _M_t(self, al: Array) -> Array:
        result: Array = (self.m0 * np.outer(al, al) + self.S1 * _sym(al, _ONES)
                         + self.J * np.ones((3, 3)))
        return result

    def M_thetaq(self, theta: Array) -> Array:
        """Joint-mode coupling block of the paper kinematics, M_θq = α̃pᵀ + 1hᵀ [kg m], (3, N)."""
        al = self._alpha(_Trig(theta))
        result: Array = np.outer(al, self.p) + np.outer(_ONES, self.h)
        return result

    def C(self, theta: Array, dtheta: Array) -> Array:
        """
        Coriolis/centripetal matrix C(θ, θ̇) of Appendix A (A7-A15), corrected.

        Corrections (model notes 4.2, 11 #5-7): in C12 the factor ρK on (L3 l + ½l²)Σθ̇ L1 s23,
        the factor l on ρK L2 (θ̇1+θ̇2) c3 L1 s23 and L3g for L2g; in C21 the factor L1 and L3g;
        C22 = −(m3 L3g − ρK l L2 c3) L2 θ̇3 s3. C13, C23, C31, C32 are kept as printed: they
        differ from the Christoffel form by a skew matrix D with Dθ̇ = 0, so C θ̇ and the
        skew-symmetry of Ṁ − 2(C + f) are unchanged. C [kg m²/s] at θ [rad], θ̇ [rad/s].
        """
        return self._C(_Trig(theta), dtheta)

    def _C(self, tr: _Trig, dth: Array) -> Array:
        c = self._C_s(tr, dth.tolist())
        return np.array([c[0:3], c[3:6], c[6:9]])

    def _C_s(self, tr: _Trig, dth: Sequence[float]) -> tuple[Any, ...]:
        L1, L2, L3g, m3 = self.L1, self.L2, self.L3g, self.m3
        rho, ell = self.rho, self.l
        d1, d2, d3 = dth
        s2, s3, s23, c3, c23 = tr.s2, tr.s3, tr.s23, tr.c3, tr.c23
        wsum = d1 + d2 + d3
        k = self.m2 * self.L2g + m3 * L2
        sp = rho * self._S_rigid
        rl = rho * ell
        lever = L1 * (d2 + d3) * c23 + L2 * d3 * c3
        c11 = (-k * L1 * d2 * s2 - m3 * L1 * L3g * s23 * (d2 + d3) - m3 * L2 * L3g * d3 * s3
               + rl * (L1 * s23 + L2 * s3) * lever)
        c12 = (-k * (d1 + d2) * L1 * s2 - m3 * wsum * L1 * L3g * s23 - m3 * L2 * L3g * d3 * s3
               - sp * wsum * L1 * s23 + rl * L2 * s3 * lever - rl * L2 * (d1 + d2) * c3 * L1 * s23
               + rl * L1 * L2 * d1 * c23 * s3)
        c13 = -m3 * L1 * L3g * wsum * s23 - m3 * L2 * L3g * wsum * s3 - sp * wsum * (L1 * s23
                                                                                    + L2 * s3)
        c21 = (k * L1 * d1 * s2 + m3 * L1 * L3g * d1 * s23 - m3 * L2 * L3g * d3 * s3
               + sp * wsum * L1 * s23 + rl * L2 * c3 * (L1 * wsum * s23 + L2 * d3 * s3)
               - rl * L1 * L2 * d1 * c23 * s3)
        c22 = -(m3 * L3g - rl * L2 * c3) * L2 * d3 * s3
        c23_ = -m3 * L2 * L3g * wsum * s3 - sp * wsum * L2 * s3
        c31 = m3 * L1 * L3g * d1 * s23 + m3 * (d1 + d2) * L2 * L3g * s3 + sp * wsum * (L1 * s23
                                                                                      + L2 * s3)
        c32 = m3 * L2 * L3g * (d1 + d2) * s3 + sp * wsum * L2 * s3
        return c11, c12, c13, c21, c22, c23_, c31, c32, 0.0 * c11

    def f(self, theta: Array, dq: Array) -> Array:
        """Return the paper's f(θ, u̇) = ρK (∫u̇ dr) W(θ) = (p·q̇) W(θ) [kg m²/s] (A22, skew)."""
        result: Array = (self.p @ dq) * self._W(_Trig(theta))
        return result

    def F(self, theta: Array, u2_0: float, u3_0: float) -> Array:
        """
        Joint torques spent on the beam, F_i = −EI u''(0) + α̃_i EI u'''(0) [N m] (A16-A18).

        ``u2_0``, ``u3_0``: root curvature u''(t,0) [1/m] and its derivative u'''(t,0) [1/m²].
        """
        result: Array = -self.EI * u2_0 * _ONES + self.EI * u3_0 * self.alpha_tilde(theta)
        return result

    def G(self, theta: Array) -> Array:
        """Link gravity torques G(θ) = ∂/∂θ of g Σ m_i y_i [N m] (A19-A21)."""
        return self._G_links(_Trig(theta))

    def _G_links(self, tr: _Trig) -> Array:
        return np.array(self._G_links_s(tr))

    def _G_links_s(self, tr: _Trig) -> tuple[Any, Any, Any]:
        # g μ_k cos φ_k in absolute angles, summed down the chain (Tᵀ).
        g, mu1, c = self.g, self._mu1_s, tr.phi_c
        g3 = g * mu1[2] * c[2]
        g2 = g * mu1[1] * c[1] + g3
        return g * mu1[0] * c[0] + g2, g2, g3

    def G_beam(self, theta: Array) -> Array:
        r"""
        Gravity torque of the undeformed beam's weight, missing from (A19)-(A21) (notes 4.1).

        .. math:: G_{beam} = ρK g [l (\tilde α \cos φ + β \sin φ) + ½ l² \cos φ\, 1] \;[N m]
        """
        return self._G_beam(_Trig(theta))

    def _G_beam(self, tr: _Trig) -> Array:
        return np.array(self._G_beam_s(tr, self._alpha_s(tr), self._beta_s(tr)))

    def _G_beam_s(self, tr: _Trig, al: Sequence[Any],
                  be: Sequence[Any]) -> tuple[Any, Any, Any]:
        gc, gs = self.g * tr.cphi, self.g * tr.sphi * self.m0
        m0, s1 = self.m0, self.S1
        return (gc * (m0 * al[0] + s1) + gs * be[0], gc * (m0 * al[1] + s1) + gs * be[1],
                gc * (m0 * al[2] + s1) + gs * be[2])

    # ----------------------------------------------------------------------------- Lagrangian

    def mass_matrix(self, theta: Array, q: Array) -> Array:
        """
        Full mass matrix M(x) of T = ½ ẋᵀ M(x) ẋ (model notes 5.1) at θ [rad], q [m].

        Blocks [[M + M_t (+ extras), M_θq], [M_θqᵀ, m_q I]]; θ may be complex (complex step).
        """
        tr = _Trig(theta)
        al, be = self._alpha(tr), self._beta(tr)
        c_bw, c_ww, c_aw, gv = self._q_coefficients(q)
        m_tt = _sym3(self._joint_mass_s(tr, al, be, self.m0, self.S1 + c_aw, self.J + c_ww,
                                        c_bw))
        m_tq = np.outer(al, self.p) + np.outer(_ONES, self.h) + np.outer(be, gv)
        n = self.n_modes
        out = np.zeros((3 + n, 3 + n), dtype=np.result_type(m_tt, m_tq))
        out[:3, :3] = m_tt
        out[:3, 3:] = m_tq
        out[3:, :3] = m_tq.T
        out[3:, 3:] = self.m_q * np.eye(n)
        return out

    def _q_coefficients(self, q: Array) -> tuple[Any, Any, Any, Array]:
        # Coefficients of T_beam in the scalars a = α̃·θ̇, b = β·θ̇, w = 1·θ̇:
        # T ∋ c_bw b w + ½ c_ww w² + c_aw a w + b gᵀq̇ (floating frame and stiffening terms).
        c_bw: Any = 0.0
        c_ww: Any = 0.0
        c_aw: Any = 0.0
        gv: Array = 0.0 * q
        if self.params.floating_frame:
            c_bw = -(self.p @ q)
            c_ww = self.m_q * (q @ q)
        if self.params.geometric_stiffening:
            h0q = self.H0 @ q
            c_ww = c_ww - q @ (self.H1 @ q)
            c_aw = -0.5 * (q @ h0q)
            gv = -h0q
        return c_bw, c_ww, c_aw, gv

    def potential_energy(self, theta: Array, q: Array) -> Any:
        """
        Potential energy U [J] (eq. 8): link gravity, strain ½Σ K_j q_j², beam weight if on.

        Zero at the height of joint 1.
        """
        tr = _Trig(theta)
        mu1, sp = self._mu1_s, tr.phi_s
        u = self.g * (mu1[0] * sp[0] + mu1[1] * sp[1] + mu1[2] * sp[2]) + 0.5 * (self.K @ (q * q))
        if self.params.beam_weight:
            p3y = self.L1 * tr.phi_s[0] + self.L2 * tr.phi_s[1] + self.L3 * tr.phi_s[2]
            u = u + self.g * (self.m0 * p3y + self.S1 * tr.sphi + tr.cphi * (self.p @ q))
            if self.params.geometric_stiffening:
                u = u - 0.5 * self.g * tr.sphi * (q @ (self.H0 @ q))
        return u

    def kinetic_energy(self, x: Array) -> Any:
        """Kinetic energy T = ½ ẋᵀ M(x) ẋ [J] of state x."""
        n = self.n_dof
        v = x[n:]
        return 0.5 * v @ (self.mass_matrix(x[:3], x[3:n]) @ v)

    def energy(self, x: Array) -> float:
        """Total mechanical energy T + U [J] of state x."""
        n = self.n_dof
        return float(self.kinetic_energy(x) + self.potential_energy(x[:3], x[3:n]))

    def generalized_forces(
        self,
        theta: Array,
        q: Array,
        dtheta: Array,
        dq: Array,
        tau: Array,
        *,
        theta_c: Array | None = None,
        dtheta_c: Array | None = None,
        joint_force: Array | None = None,
    ) -> tuple[Array, Array, Array, Array]:
        """Mass blocks and right-hand side of M(x)ẍ = r: M_θθ, M_θq, r_θ, r_q (accelerations)."""
        tc = theta if theta_c is None else theta_c
        dtc = dtheta if dtheta_c is None else dtheta_c
        tr = _Trig(tc)
        al, be, r_th, r_q, coef, gv = self._rhs_terms(tr, dtc, dtheta, q, dq, tau, joint_force)
        c_bw, c_ww, c_aw = coef
        m_tt = _sym3(self._joint_mass_s(tr, al, be, self.m0, self.S1 + c_aw, self.J + c_ww,
                                        c_bw))
        m_tq = np.outer(al, self.p) + np.outer(_ONES, self.h)
        if gv is not None:
            m_tq += np.outer(be, gv)
        return m_tt, m_tq, np.array(r_th), r_q

    def force_jacobian(self, theta_c: Array,
                       dtheta_c: Array) -> tuple[FloatArray, FloatArray, FloatArray]:
        """
        Coefficients of the right-hand side r of ``generalized_forces`` in q, θ̇ and q̇.

        For the paper kinematics (no floating frame, no geometric stiffening) r is affine in
        the state's q, θ̇, q̇ once the coefficients are evaluated at θ_c, θ̇_c, and the mass
        blocks do not depend on the state: the observer (eq. 23) builds its exact Jacobian from
        these (docs/observer.md, "Two paths").

        Returns ∂r/∂q (3+N, N), ∂r/∂θ̇ (3+N, 3), ∂r/∂q̇ (3+N, N), rows [r_θ, r_q]. r does not
        depend on the state's θ (only on θ_c) nor, linearly, on anything else but τ and
        joint_force, which enter r_θ with +1 and −1. ValueError with the floating-frame or
        stiffening terms on (r is then not affine in q, θ̇, q̇).
        """
        if self._extras:
            msg = 'force_jacobian: r is affine only without floating frame and stiffening'
            raise ValueError(msg)
        tr = _Trig(theta_c)
        n = self.n_modes
        al = np.array(self._alpha_s(tr))
        ald = self._alpha_dot(tr, dtheta_c)
        d_q = np.zeros((3 + n, n))
        d_dth = np.zeros((3 + n, 3))
        d_dq = np.zeros((3 + n, n))
        # r_θ ∋ −C(θc,θ̇c)θ̇ − (α̃̇(θc,θ̇c)·θ̇)(m0α̃ + S1 1) − (p·q̇) W(θc)θ̇c;
        # r_q ∋ −(α̃̇·θ̇)p − Kq − Dq̇ (see _rhs_terms).
        d_dth[:3] = -self.C(theta_c, dtheta_c) - np.outer(self.m0 * al + self.S1, ald)
        d_dth[3:] = -np.outer(self.p, ald)
        d_dq[:3] = -np.outer(self._W(tr) @ dtheta_c, self.p)
        d_q[3:] = -np.diag(self.K)
        if self._damped:
            d_dq[3:] = -np.diag(self.damping)
        if self.params.beam_weight:
            # Axial part of the weight, g sin φ (p·q) on every joint.
            d_q[:3] = self.g * tr.sphi * np.outer(_ONES, self.p)
        return d_q, d_dth, d_dq

    def _rhs_terms(self, tr: _Trig, dtc: Array, dth: Array, q: Array, dq: Array, tau: Array,
                   joint_force: Array | None) -> tuple[tuple[Any, ...], tuple[Any, ...],
                                                        list[Any], Array, tuple[Any, Any, Any],
                                                        Array | None]:
        # Right-hand side of M(x)ẍ = r. Paper form (eq. 11 with F by force summation):
        # τ − G − Cθ̇ − fθ̇_c − (α̃̇·θ̇)(m0α̃ + S1 1), and −(α̃̇·θ̇)p − Kq for the modes; then
        # damping, weight and the floating-frame/stiffening terms when switched on. The
        # joints in Python scalars (cheaper than numpy calls on 3-vectors), the modes as arrays.
        # Also returns the q-dependent mass coefficients (c_bw, c_ww, c_aw) and g(q).
        d = dth.tolist()
        dc = dtc.tolist() if dtc is not dth else d
        al, be = self._alpha_s(tr), self._beta_s(tr)
        ad1, ad2 = self._alpha_dot_s(tr, dc)
        ald_v = ad1 * d[0] + ad2 * d[1]
        pdq = float(self.p @ dq)
        c = self._C_s(tr, dc)
        wv = self._W_times_s(tr, dc)
        g = self._G_links_s(tr)
        t = tau.tolist()
        rig_a, rig_1 = ald_v * self.m0, ald_v * self.S1
        r_th = [t[i] - g[i] - (c[3 * i] * d[0] + c[3 * i + 1] * d[1] + c[3 * i + 2] * d[2])
                - pdq * wv[i] - (rig_a * al[i] + rig_1) for i in range(3)]
        r_q = -ald_v * self.p - self.K * q
        if self._damped:
            r_q -= self.damping * dq
        if self.params.beam_weight:
            gb = self._G_beam_s(tr, al, be)
            axial = self.g * tr.sphi * float(self.p @ q)
            r_th = [r_th[i] - gb[i] + axial for i in range(3)]
            r_q -= (self.g * tr.cphi) * self.p
        if joint_force is not None:
            f = joint_force.tolist()
            r_th = [r_th[i] - f[i] for i in range(3)]
        if not self._extras:
            return al, be, r_th, r_q, (0.0, 0.0, 0.0), None
        return self._extra_terms(tr, al, be, ald_v, dc, d, q, dq, r_th, r_q)

    def _extra_terms(self, tr: _Trig, al: tuple[Any, ...], be: tuple[Any, ...], ald_v: float,
                     dc: list[float], d: list[float], q: Array, dq: Array, r_th: list[Any],
                     r_q: Array) -> tuple[tuple[Any, ...], tuple[Any, ...], list[Any], Array,
                                          tuple[Any, Any, Any], Array]:
        # Floating-frame and geometric-stiffening terms of the Lagrangian (model notes 5.1)
        # from T ∋ c_bw(q) b w + ½ c_ww(q) w² + c_aw(q) a w + b g(q)ᵀq̇ (docs/model.md §3):
        # velocity terms α̃ ċ_aw w + β(ċ_bw w + ġ·q̇) + 1(c_aw α̃̇·θ̇ + ċ_ww w + ċ_bw b
        # + c_bw β̇·θ̇ + ċ_aw a) + c_aw w Wθ̇ + (c_bw w + g·q̇)(β̇ − ∇θ(β·θ̇)) on the joints,
        # g β̇·θ̇ + b w p − w²(m_q q − H1 q) + a w H0 q on the modes.
        c_bw, c_ww, c_aw, gv = self._q_coefficients(q)
        a = al[0] * d[0] + al[1] * d[1] + al[2] * d[2]
        b = be[0] * d[0] + be[1] * d[1]
        w = d[0] + d[1] + d[2]
        bd2 = self.L2 * tr.c3 * dc[2]
        bed_v = (self.L1 * tr.c23 * (dc[1] + dc[2]) + bd2) * d[0] + bd2 * d[1]
        dc_bw: Any = 0.0
        dc_ww: Any = 0.0
        dc_aw: Any = 0.0
        dg_dq: Any = 0.0
        gdq = 0.0
        bias_q = gv * bed_v
        if self.params.floating_frame:
            dc_bw = -float(self.p @ dq)
            dc_ww = 2.0 * self.m_q * float(q @ dq)
            bias_q = bias_q + (b * w) * self.p - (w * w * self.m_q) * q
        if self.params.geometric_stiffening:
            h0q = -gv
            h0dq = self.H0 @ dq
            h1q = self.H1 @ q
            dc_ww -= 2.0 * float(h1q @ dq)
            dc_aw = -float(q @ h0dq)
            dg_dq = -float(dq @ h0dq)
            gdq = float(gv @ dq)
            bias_q = bias_q + (w * w) * h1q + (a * w) * h0q
            if self.params.beam_weight:
                hw = 0.5 * self.g * tr.cphi * float(q @ h0q)
                r_th = [r_th[i] + hw for i in range(3)]
                r_q = r_q + (self.g * tr.sphi) * h0q
        wv = self._W_times_s(tr, dc)
        # (β̇ − ∇θ(β·θ̇)) at θ̇_c, the β counterpart of W θ̇.
        ca, cb = self.L1 * tr.c23, self.L2 * tr.c3
        wb = (ca * (dc[1] + dc[2]) + cb * dc[2], cb * dc[2] - ca * dc[0],
              -ca * dc[0] - cb * (dc[0] + dc[1]))
        ones = c_aw * ald_v + dc_ww * w + dc_bw * b + c_bw * bed_v + dc_aw * a
        k_a, k_b, k_w, k_wb = dc_aw * w, dc_bw * w + dg_dq, c_aw * w, c_bw * w + gdq
        r_th = [r_th[i] - (al[i] * k_a + be[i] * k_b + ones + k_w * wv[i] + k_wb * wb[i])
                for i in range(3)]
        return al, be, r_th, r_q - bias_q, (c_bw, c_ww, c_aw), gv

    def accelerations(
        self,
        theta: Array,
        q: Array,
        dtheta: Array,
        dq: Array,
        tau: Array,
        *,
        theta_c: Array | None = None,
        dtheta_c: Array | None = None,
        joint_force: Array | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        r"""
        Solve the coupled joint + mode equations for θ̈ and q̈.

        .. math::

            \begin{bmatrix} M(θ_c) + M_t(θ_c) & M_{θq}(θ_c) \\ M_{θq}^T & m_q I \end{bmatrix}
            \begin{bmatrix} θ̈ \\ q̈ \end{bmatrix} =
            \begin{bmatrix} τ - G(θ_c) - C(θ_c, θ̇_c) θ̇ - (p·q̇) W(θ_c) θ̇_c
                 - (\dot{\tilde α}(θ_c, θ̇_c)·θ̇)(m_0 \tilde α + S_1 1) - F_{extra}
            \\ -(\dot{\tilde α}(θ_c, θ̇_c)·θ̇) p - K q - D q̇ \end{bmatrix}

        With θ_c = θ and θ̇_c = θ̇ (the defaults) this is the plant. The observer (eq. 23,
        model notes 6) passes its own θ̂, q̂, θ̂̇, q̂̇ as the state, the measured θ, θ̇ as θ_c,
        θ̇_c, and its injection kd(θ̂̇ − θ̇) + kp(θ̂ − θ) as ``joint_force``. Solved with the 3×3
        Schur complement of the diagonal M_qq = m_q I. State θ [rad], q [m], θ̇ [rad/s], q̇
        [m/s]; τ [N m]; ``joint_force`` [N m] is moved to the left-hand side. The extra terms
        (floating frame, stiffening) take coefficients at θ_c, their time derivatives with θ̇_c,
        the rest from the state. Returns θ̈ [rad/s²] and q̈ [m/s²].
        """
        tc = theta if theta_c is None else theta_c
        dtc = dtheta if dtheta_c is None else dtheta_c
        tr = _Trig(tc)
        al, be, r_th, r_q, coef, gv = self._rhs_terms(tr, dtc, dtheta, q, dq, tau, joint_force)
        c_bw, c_ww, c_aw = coef
        mq = self.m_q
        # Schur complement M_θθ − M_θq M_θqᵀ/m_q with M_θq = α̃pᵀ + 1hᵀ + βgᵀ: the same
        # structure as M_θθ, with the beam's rigid moments m0, S1, J reduced by what the modes
        # carry (p·p, p·h, h·h over m_q) and β terms from g (zero for the paper kinematics).
        pr = float(self.p @ r_q) / mq
        hr = float(self.h @ r_q) / mq
        if gv is None:
            schur = self._joint_mass_s(tr, al, be, self.m0 - self._pp, self.S1 - self._ph,
                                       self.J - self._hh)
            rhs = [r_th[i] - (al[i] * pr + hr) for i in range(3)]
        else:
            pg, hg, gg = (float(self.p @ gv) / mq, float(self.h @ gv) / mq,
                          float(gv @ gv) / mq)
            schur = self._joint_mass_s(tr, al, be, self.m0 - self._pp,
                                       self.S1 + c_aw - self._ph, self.J + c_ww - self._hh,
                                       c_bw - hg, -pg, -gg)
            gr = float(gv @ r_q) / mq
            rhs = [r_th[i] - (al[i] * pr + hr + be[i] * gr) for i in range(3)]
        dd = _solve_sym3(schur, rhs)
        ddq: FloatArray = (r_q - (al[0] * dd[0] + al[1] * dd[1] + al[2] * dd[2]) * self.p
                           - (dd[0] + dd[1] + dd[2]) * self.h) / mq
        if gv is not None:
            ddq -= (be[0] * dd[0] + be[1] * dd[1]) / mq * gv
        return np.array(dd), ddq

    def rhs(self, x: FloatArray, tau: FloatArray) -> FloatArray:
        """State derivative ẋ = [θ̇, q̇, θ̈, q̈] of the plant at x = [θ, q, θ̇, q̇], τ [N m]."""
        n = self.n_dof
        ddth, ddq = self.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], tau)
        return np.concatenate((x[n:], ddth, ddq))

    # ----------------------------------------------------------------------------- beam field

    def shape_matrix(self, r: FloatArray, derivative: int = 0) -> FloatArray:
        """Matrix Φ [m^-k] with u^{(k)}(t, r_p) = Φ[p]·q, r_p ∈ [0, l] [m], k = ``derivative``."""
        x = np.asarray(r) / self.l
        result: FloatArray = self.modes.shape(x, derivative) / self.l**derivative
        return result

    def deflection(self, q: FloatArray, r: FloatArray) -> FloatArray:
        """Return u(t, r) [m] at abscissae r [m] for modal coordinates q [m]."""
        result: FloatArray = self.shape_matrix(r) @ q
        return result

    def tip_deflection(self, q: FloatArray) -> float:
        """Return u(t, l) = Σ φ_j(1) q_j with φ_j(1) = 2(−1)^{j+1} [m]."""
        return float(self.modes.shape(1.0)[0] @ q)

    def root_loads_modal(self, q: FloatArray) -> tuple[float, float]:
        """Root moment EI u''(t,0) [N m] and shear EI u'''(t,0) [N] from the mode derivatives.

        They converge slowly in N (notes 5.3).
        """
        return (float(self.EI * (self.curvature_modal @ q)),
                float(self.EI * (self.shear_modal @ q)))

    def root_loads(self, x: FloatArray, ddtheta: FloatArray, ddq: FloatArray, *,
                   theta_c: FloatArray | None = None,
                   dtheta_c: FloatArray | None = None) -> tuple[float, float]:
        r"""
        Root moment and shear by force summation (integrated inertial load, notes 4.1, 5.3).

        .. math::

            EI u'''(0) = ρK∫(a_n + g\cos φ)dr = m_0 \tilde α·θ̈ + S_1 Σθ̈
                + m_0 \dot{\tilde α}·θ̇ + p·q̈ \;[+ m_0 φ̇ A_e − φ̇² p·q] \;[+ m_0 g \cos φ]

            −EI u''(0) = S_1 \tilde α·θ̈ + J Σθ̈ + S_1 \dot{\tilde α}·θ̇ + h·q̈
                \;[+ S_1 φ̇ A_e − φ̇² h·q] \;[+ S_1 g \cos φ] \;[+ ∫ N u' dr]

        Brackets: floating frame, beam weight, geometric stiffening (axial force N, notes 4.4).
        Converges as fast as the deflection (unlike ``root_loads_modal``). θ̈, q̈ from
        ``accelerations`` at x; θ_c, θ̇_c as there (the observer's F̂, model notes 6-7).
        Returns EI u''(t,0) [N m] and EI u'''(t,0) [N].
        """
        n = self.n_dof
        q, dth = x[3:n], x[n:n + 3]
        tr = _Trig(x[:3] if theta_c is None else theta_c)
        dtc = dth if dtheta_c is None else dtheta_c
        al = self._alpha(tr)
        ald_v = self._alpha_dot(tr, dtc) @ dth
        w_acc = ddtheta[0] + ddtheta[1] + ddtheta[2]
        shear = self.m0 * (al @ ddtheta) + self.S1 * w_acc + self.m0 * ald_v + self.p @ ddq
        moment = self.S1 * (al @ ddtheta) + self.J * w_acc + self.S1 * ald_v + self.h @ ddq
        w = dth[0] + dth[1] + dth[2]
        if self.params.floating_frame:
            b = self._beta(tr) @ dth
            shear += self.m0 * w * b - w * w * (self.p @ q)
            moment += self.S1 * w * b - w * w * (self.h @ q)
        if self.params.beam_weight:
            shear += self.m0 * self.g * tr.cphi
            moment += self.S1 * self.g * tr.cphi
        if self.params.geometric_stiffening:
            # ∫N u' dr with N = ρK[½(l²−r²)φ̇² − (l−r)(a_e + g sin φ)]: ∫½(1−x²)φ' = ∫xφ and
            # ∫(1−x)φ' = ∫φ turn it into h and p.
            a_e = (self._beta(tr) @ ddtheta + self._beta_dot(tr, dtc) @ dth - w * (al @ dth))
            if self.params.beam_weight:
                a_e += self.g * tr.sphi
            moment += w * w * (self.h @ q) / self.l - a_e * (self.p @ q)
        return float(-moment), float(shear)

    # ----------------------------------------------------------------------------- locked arm

    def locked_stiffness(self, theta: FloatArray) -> FloatArray:
        """Modal stiffness [N/m], arm locked at θ: K, − g sin φ H0 with weight and stiffening."""
        k = np.diag(self.K)
        if self.params.beam_weight and self.params.geometric_stiffening:
            k = k - self.g * float(np.sin(np.sum(theta))) * self.H0
        return k

    def locked_static_deflection(self, theta: FloatArray) -> FloatArray:
        """
        Return the static modal coordinates q under the beam's own weight, arm locked at θ.

        Solves (K − [stiffening] g sin φ H0) q = −g cos φ p whether or not ``beam_weight`` is
        on in the dynamics (the controller's matched gravity needs it for the paper model too).
        """
        phi = float(np.sum(theta))
        k = np.diag(self.K)
        if self.params.geometric_stiffening:
            k = k - self.g * np.sin(phi) * self.H0
        result: FloatArray = np.linalg.solve(k, -self.g * np.cos(phi) * self.p)
        return result

    def beam_weight_torque(self, theta: FloatArray, q: FloatArray | None = None) -> FloatArray:
        r"""
        Joint torques of the beam's weight, ∂U_weight/∂θ (static joint load, notes 4.1).

        .. math:: G_{beam}(θ) − g \sin φ (p·q) 1 \;[− ½ g \cos φ\, qᵀH_0q\, 1]

        [N m], what τ must add to G(θ) to hold the arm still; q [m] defaults to the static
        deflection under the weight.
        """
        if q is None:
            q = self.locked_static_deflection(theta)
        tr = _Trig(theta)
        extra = -self.g * tr.sphi * (self.p @ q)
        if self.params.geometric_stiffening:
            extra -= 0.5 * self.g * tr.cphi * (q @ (self.H0 @ q))
        result: FloatArray = (self._G_beam(tr) + extra * _ONES).astype(float)
        return result

    def clamped_frequencies(self, theta: FloatArray) -> FloatArray:
        """Natural frequencies ω_j [rad/s], ascending, of the beam clamped to the arm locked at θ.

        √(K_j/m_q) unless weight and stiffening are both on.
        """
        lam = np.linalg.eigvalsh(self.locked_stiffness(theta) / self.m_q)
        result: FloatArray = np.sqrt(lam)
        return result

    def state(self, theta: FloatArray, q: FloatArray | None = None,
              dtheta: FloatArray | None = None, dq: FloatArray | None = None) -> FloatArray:
        """Assemble x = [θ, q, θ̇, q̇] (missing parts zero)."""
        n = self.n_modes
        z = np.zeros(n)
        return np.concatenate((np.asarray(theta, dtype=float), z if q is None else q,
                               np.zeros(3) if dtheta is None else dtheta,
                               z if dq is None else dq))

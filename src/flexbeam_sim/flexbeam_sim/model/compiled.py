"""Optional compiled (numba) kernel of the plant's RK4 period, paper kinematics only.

`ArmBeamModel.rhs` is the reference; this module evaluates the same right-hand side
(``accelerations`` with θ_c = θ, θ̇_c = θ̇: eq. 11 with F by force summation, the 3×3 Schur
complement of M_qq = m_q I, link gravity, and the beam weight and modal damping when switched
on) in compiled scalar code, and runs the n RK4 sub-steps of one period in one call. A Python
call of ``rhs`` costs ≈ 28 µs; at N = 8 one period needs 16 of them (docs/performance.md),
so only compiled code reaches the real-time factors of issue 7.

It is used by `flexbeam_sim.integrators.FixedStepIntegrator` when numba is installed (extra
``fast``) and the model has neither the floating-frame nor the stiffening terms; otherwise the
integrator runs the numpy path. ``FLEXBEAM_COMPILED=0`` disables it. The kernel is checked
against ``ArmBeamModel.rhs`` in ``tests/sim/test_compiled_kernel.py``. `period_kernel` compiles
at construction (``cache=True``: once per machine, ≈ 13 s wall / 4 s CPU on the loaded team
machine; later processes load the cache in ≈ 2 s including ``import numba``).
"""

from __future__ import annotations

from collections.abc import Callable
import os
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]
Kernel = Callable[[FloatArray, FloatArray, float, int], FloatArray]

# Layout of the scalar constants vector handed to the kernel.
_SCALARS = ('L1', 'L2', 'L3', 'L2g', 'L3g', 'm2', 'm3', 'rho', 'l', 'g', 'm0', 'S1', 'J',
            'm_q', '_pp', '_ph', '_hh', '_S_rigid')


def _rhs_scalar(x: Any, tau: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any,
                damping: Any, beam_weight: bool, out: Any) -> None:
    # Same terms, same order as ArmBeamModel._rhs_terms / accelerations (gv is None path).
    l1, l2, l3, l2g, l3g, m2, m3, rho, ell, g, m0, s1, jj, mq, pp, ph, hh, s_rigid = (
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12],
        c[13], c[14], c[15], c[16], c[17])
    nm = p.shape[0]
    nd = 3 + nm
    t1, t2, t3 = x[0], x[1], x[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    s2, s3, s23 = np.sin(t2), np.sin(t3), np.sin(t2 + t3)
    c2, c3, c23 = np.cos(t2), np.cos(t3), np.cos(t2 + t3)
    pc1, pc2, pc3 = np.cos(t1), np.cos(t1 + t2), np.cos(t1 + t2 + t3)
    sphi = np.sin(t1 + t2 + t3)
    # α̃, β
    a3 = l3
    a2 = l2 * c3 + a3
    a1 = l1 * c23 + a2
    b2 = l2 * s3
    b1 = l1 * s23 + b2
    # dα̃/dt · θ̇
    ad2 = -l2 * s3 * d3
    ad1 = -l1 * s23 * (d2 + d3) + ad2
    ald_v = ad1 * d1 + ad2 * d2
    pdq = 0.0
    for j in range(nm):
        pdq += p[j] * x[nd + 3 + j]
    # C(θ, θ̇) θ̇
    wsum = d1 + d2 + d3
    kk = m2 * l2g + m3 * l2
    sp = rho * s_rigid
    rl = rho * ell
    lever = l1 * (d2 + d3) * c23 + l2 * d3 * c3
    c11 = (-kk * l1 * d2 * s2 - m3 * l1 * l3g * s23 * (d2 + d3) - m3 * l2 * l3g * d3 * s3
           + rl * (l1 * s23 + l2 * s3) * lever)
    c12 = (-kk * (d1 + d2) * l1 * s2 - m3 * wsum * l1 * l3g * s23 - m3 * l2 * l3g * d3 * s3
           - sp * wsum * l1 * s23 + rl * l2 * s3 * lever - rl * l2 * (d1 + d2) * c3 * l1 * s23
           + rl * l1 * l2 * d1 * c23 * s3)
    c13 = -m3 * l1 * l3g * wsum * s23 - m3 * l2 * l3g * wsum * s3 - sp * wsum * (l1 * s23
                                                                                + l2 * s3)
    c21 = (kk * l1 * d1 * s2 + m3 * l1 * l3g * d1 * s23 - m3 * l2 * l3g * d3 * s3
           + sp * wsum * l1 * s23 + rl * l2 * c3 * (l1 * wsum * s23 + l2 * d3 * s3)
           - rl * l1 * l2 * d1 * c23 * s3)
    c22 = -(m3 * l3g - rl * l2 * c3) * l2 * d3 * s3
    c23_ = -m3 * l2 * l3g * wsum * s3 - sp * wsum * l2 * s3
    c31 = m3 * l1 * l3g * d1 * s23 + m3 * (d1 + d2) * l2 * l3g * s3 + sp * wsum * (l1 * s23
                                                                                  + l2 * s3)
    c32 = m3 * l2 * l3g * (d1 + d2) * s3 + sp * wsum * l2 * s3
    c33 = 0.0 * c11
    # W(θ) θ̇
    wa = l1 * s23
    wb = l2 * s3
    wv1 = -wa * d2 - (wa + wb) * d3
    wv2 = wa * d1 - wb * d3
    wv3 = (wa + wb) * d1 + wb * d2
    # Link gravity
    g3 = g * mu1[2] * pc3
    g2 = g * mu1[1] * pc2 + g3
    g1 = g * mu1[0] * pc1 + g2
    rig_a, rig_1 = ald_v * m0, ald_v * s1
    r1 = (tau[0] - g1 - (c11 * d1 + c12 * d2 + c13 * d3) - pdq * wv1 - (rig_a * a1 + rig_1))
    r2 = (tau[1] - g2 - (c21 * d1 + c22 * d2 + c23_ * d3) - pdq * wv2 - (rig_a * a2 + rig_1))
    r3 = (tau[2] - g3 - (c31 * d1 + c32 * d2 + c33 * d3) - pdq * wv3 - (rig_a * a3 + rig_1))
    r_q = np.empty(nm)
    for j in range(nm):
        r_q[j] = -ald_v * p[j] - k[j] * x[3 + j]
        r_q[j] -= damping[j] * x[nd + 3 + j]
    if beam_weight:
        b3 = 0.0 * b2
        gc, gs = g * pc3, g * sphi * m0
        pq = 0.0
        for j in range(nm):
            pq += p[j] * x[3 + j]
        axial = g * sphi * pq
        r1 = r1 - (gc * (m0 * a1 + s1) + gs * b1) + axial
        r2 = r2 - (gc * (m0 * a2 + s1) + gs * b2) + axial
        r3 = r3 - (gc * (m0 * a3 + s1) + gs * b3) + axial
        for j in range(nm):
            r_q[j] -= (g * pc3) * p[j]
    # Schur complement (ArmBeamModel._joint_mass_s with c_aa, c_a1, c_11 = m0 − pp, S1 − ph,
    # J − hh) and its adjugate solve (_solve_sym3).
    pr = 0.0
    hr = 0.0
    for j in range(nm):
        pr += p[j] * r_q[j]
        hr += h[j] * r_q[j]
    pr /= mq
    hr /= mq
    c_aa, c_a1, c_11 = m0 - pp, s1 - ph, jj - hh
    a12, a13, a23 = mu[1] * c2, mu[2] * c23, mu[4] * c3
    l33 = mu[5]
    l23 = a23 + mu[5]
    l22 = mu[3] + 2.0 * a23 + mu[5]
    l13 = a13 + l23
    l12 = a12 + a13 + l22
    l11 = mu[0] + 2.0 * (a12 + a13) + l22
    b3 = 0.0 * b2
    e11 = l11 + m0 * b1 * b1 + c_aa * a1 * a1 + c_a1 * (a1 + a1) + c_11
    e12 = l12 + m0 * b1 * b2 + c_aa * a1 * a2 + c_a1 * (a1 + a2) + c_11
    e13 = l13 + m0 * b1 * b3 + c_aa * a1 * a3 + c_a1 * (a1 + a3) + c_11
    e22 = l22 + m0 * b2 * b2 + c_aa * a2 * a2 + c_a1 * (a2 + a2) + c_11
    e23 = l23 + m0 * b2 * b3 + c_aa * a2 * a3 + c_a1 * (a2 + a3) + c_11
    e33 = l33 + m0 * b3 * b3 + c_aa * a3 * a3 + c_a1 * (a3 + a3) + c_11
    q1 = r1 - (a1 * pr + hr)
    q2 = r2 - (a2 * pr + hr)
    q3 = r3 - (a3 * pr + hr)
    k11, k12, k13 = e22 * e33 - e23 * e23, e13 * e23 - e12 * e33, e12 * e23 - e13 * e22
    k22, k23, k33 = e11 * e33 - e13 * e13, e12 * e13 - e11 * e23, e11 * e22 - e12 * e12
    inv_det = 1.0 / (e11 * k11 + e12 * k12 + e13 * k13)
    dd1 = (k11 * q1 + k12 * q2 + k13 * q3) * inv_det
    dd2 = (k12 * q1 + k22 * q2 + k23 * q3) * inv_det
    dd3 = (k13 * q1 + k23 * q2 + k33 * q3) * inv_det
    for i in range(nd):
        out[i] = x[nd + i]
    out[nd], out[nd + 1], out[nd + 2] = dd1, dd2, dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3
    sdd = dd1 + dd2 + dd3
    for j in range(nm):
        out[nd + 3 + j] = (r_q[j] - ald * p[j] - sdd * h[j]) / mq


def _rk4_period(x0: Any, tau: Any, h: float, substeps: int, c: Any, mu: Any, mu1: Any, p: Any,
                hv: Any, k: Any, damping: Any, beam_weight: bool) -> Any:
    # integrators.rk4_step, n times: x + h/6 (k1 + 2(k2 + k3) + k4).
    size = x0.shape[0]
    x = x0.copy()
    k1, k2, k3, k4 = np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    y = np.empty(size)
    for _ in range(substeps):
        _rhs(x, tau, c, mu, mu1, p, hv, k, damping, beam_weight, k1)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k1[i]
        _rhs(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, k2)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k2[i]
        _rhs(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, k3)
        for i in range(size):
            y[i] = x[i] + h * k3[i]
        _rhs(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, k4)
        for i in range(size):
            x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return x


def available() -> bool:
    """Whether numba is importable and the kernel is not disabled (``FLEXBEAM_COMPILED=0``)."""
    if os.environ.get('FLEXBEAM_COMPILED', '1') == '0':
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


_COMPILED: dict[str, Any] = {}


def _compiled() -> tuple[Any, Any]:
    if not _COMPILED:
        from numba import njit

        global _rhs
        _rhs = njit(cache=True)(_rhs_scalar)
        _COMPILED['rhs'] = _rhs
        _COMPILED['period'] = njit(cache=True)(_rk4_period)
    return _COMPILED['rhs'], _COMPILED['period']


# The name the RK4 loop calls; the compiled function once `_compiled` has run.
_rhs = _rhs_scalar


def _constants(model: ArmBeamModel) -> tuple[FloatArray, ...]:
    c = np.array([float(getattr(model, name)) for name in _SCALARS])
    damping = (np.asarray(model.damping, dtype=float) if model.params.damping_ratio > 0.0
               else np.zeros(model.n_modes))
    return (c, np.array(model._mu_s, dtype=float), np.array(model._mu1_s, dtype=float),
            np.asarray(model.p, dtype=float), np.asarray(model.h, dtype=float),
            np.asarray(model.K, dtype=float), damping)


def supports(model: ArmBeamModel) -> bool:
    """Whether the kernel covers the model (no floating-frame or stiffening terms)."""
    return not (model.params.floating_frame or model.params.geometric_stiffening)


def rhs_function(model: ArmBeamModel) -> Callable[[FloatArray, FloatArray], FloatArray] | None:
    """Compiled ẋ = f(x, τ) of the model (as ``model.rhs``), or None when not available."""
    if not (available() and supports(model)):
        return None
    rhs, _ = _compiled()
    consts = _constants(model)
    beam_weight = bool(model.params.beam_weight)

    def f(x: FloatArray, tau: FloatArray) -> FloatArray:
        out = np.empty(x.shape[0])
        rhs(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(tau, dtype=float),
            *consts, beam_weight, out)
        return out

    return f


def period_kernel(model: ArmBeamModel) -> Kernel | None:
    """
    Compiled RK4 period ``step(x, τ, h, n) -> x(t + n h)``, or None when not available.

    Parameters
    ----------
    model : ArmBeamModel
        The plant model (paper kinematics; beam weight and damping allowed).

    Returns
    -------
    callable or None
        The kernel, or None without numba, with ``FLEXBEAM_COMPILED=0``, or for a model with
        floating-frame or stiffening terms.
    """
    if not (available() and supports(model)):
        return None
    _, period = _compiled()
    consts = _constants(model)
    beam_weight = bool(model.params.beam_weight)
    # Compile (or load the cache) now, not inside the first real-time period.
    period(np.zeros(model.n_state), np.zeros(3), 0.0, 0, *consts, beam_weight)

    def step(x: FloatArray, tau: FloatArray, h: float, substeps: int) -> FloatArray:
        result: FloatArray = period(np.ascontiguousarray(x, dtype=float),
                                    np.ascontiguousarray(tau, dtype=float), float(h),
                                    int(substeps), *consts, beam_weight)
        return result

    return step

"""Compiled (numba) form of `ArmBeamModel`: right-hand side, RK4 period, energy, root loads.

`ArmBeamModel` is the reference; this module evaluates the same terms in compiled scalar code
(a period needs 4n calls of the right-hand side: docs/performance.md).
One kernel serves every model: the switches of ``ModelParams`` (beam weight, floating frame,
geometric stiffening; modal damping by its coefficients) are flags read from the packed
constants (`packed_constants`, built from the public ``ArmBeamModel.kernel_constants``), so
each term is written once:

* `joint_terms`: the right-hand side r of eq. 11 with F by force summation (τ − G − Cθ̇ −
  fθ̇_c − (α̃̇·θ̇)(m0α̃ + S1 1), −(α̃̇·θ̇)p − Kq − Dq̇, and the beam weight) with its
  coefficients evaluated at θ_c, θ̇_c (``ArmBeamModel._rhs_terms``), into a terms array of
  the layout below; the observer's kernel (`flexbeam_observer.compiled`) calls it with the
  measured θ_c, θ̇_c;
* `schur` and `solve`: the 3×3 Schur complement of M_qq = m_q I, its adjugate and the solve
  (``ArmBeamModel.accelerations``);
* `_rhs`: ẋ of the plant, with the floating-frame and stiffening terms when switched on
  (``ArmBeamModel._extra_terms``);
* `_energy`, `root_loads`: ``ArmBeamModel.energy`` and ``root_loads`` (force summation);
* `advance_period`: n RK4 sub-steps of one period in place, then the blow-up bookkeeping.

The kernels are checked against ``ArmBeamModel`` to 1e-12 (tests/sim/test_compiled_kernel.py,
test_compiled_full_model.py). They are compiled on first use (`period_kernel`) with numba's
``cache=True``. numba's cache watches each function's own file only (numba issue #1833), so
every module whose kernels inline another module's calls `drop_stale_cache` first.

Terms array (`TERMS_SIZE` floats): α̃(θ_c) 0-2 [m], β1, β2 3-4 [m], α̃̇1, α̃̇2 5-6 [m/s],
C11 C12 C13 C21 C22 C23 C31 C32 7-14 [kg m²/s], W(θ_c)θ̇_c 15-17 [m/s], r_θ 18-20 [N m],
g sin φ_c (0 without the beam weight) 21 [m/s²], cos θ2, cos θ3, cos(θ2+θ3) 22-24,
cos φ_c 25, sin θ3, sin(θ2+θ3) 26-27, sin φ_c 28, the Schur complement's adjugate k11 k12
k13 k22 k23 k33 and 1/det 30-36.
"""

from __future__ import annotations

from collections.abc import Callable
import contextlib
import functools
import hashlib
from pathlib import Path
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import ParameterError

if TYPE_CHECKING:
    from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]

#: Values of the terms array (module docstring).
TERMS_SIZE = 40
# Packed constants: the 19 scalars of KernelConstants, μ (6), μ1 (3), the switches (1 beam
# weight + 2 floating frame + 4 stiffening), p, h, K, D (N each), H0, H1 (N² each, by columns).
_MU, _MU1, _SWITCHES, _MODES = 19, 25, 28, 29
_FLOATING, _STIFFENING = 2, 4


def packed_constants(model: ArmBeamModel) -> FloatArray:
    """Return ``model.kernel_constants()`` in the one array the kernels read (see `unpack`)."""
    kc = model.kernel_constants()
    switches = (int(kc.beam_weight) + _FLOATING * int(kc.floating_frame)
                + _STIFFENING * int(kc.geometric_stiffening))
    return np.ascontiguousarray(np.concatenate((
        kc.scalars, kc.mu, kc.mu1, [float(switches)], kc.p, kc.h, kc.K, kc.damping,
        kc.H0.ravel(order='F'), kc.H1.ravel(order='F'))), dtype=np.float64)


def unpack(consts: Any) -> tuple[Any, ...]:
    """
    Return the packed constants as one tuple, the model arguments of the kernels.

    (scalars, μ, μ1, p, h, K, D, beam weight, floating frame, stiffening, H0, H1): views of
    `packed_constants`, the switches as bools.
    """
    switches = int(consts[_SWITCHES])
    rest = consts.shape[0] - _MODES
    nm = int(np.sqrt(1.0 + 0.5 * rest) + 0.5) - 1
    m = _MODES
    e = m + 4 * nm
    return (consts[:_MU], consts[_MU:_MU1], consts[_MU1:_SWITCHES], consts[m:m + nm],
            consts[m + nm:m + 2 * nm], consts[m + 2 * nm:m + 3 * nm], consts[m + 3 * nm:e],
            (switches & 1) != 0, (switches & _FLOATING) != 0, (switches & _STIFFENING) != 0,
            consts[e:e + nm * nm], consts[e + nm * nm:e + 2 * nm * nm])


def _trig(t1: Any, t2: Any, t3: Any) -> tuple[float, ...]:
    # sin/cos of θ1, θ2, θ3 by six calls, of θ2+θ3, θ1+θ2 and φ by the addition theorems.
    s1, pc1 = np.sin(t1), np.cos(t1)
    s2, s3 = np.sin(t2), np.sin(t3)
    c2, c3 = np.cos(t2), np.cos(t3)
    s23, c23 = s2 * c3 + c2 * s3, c2 * c3 - s2 * s3
    s12, pc2 = s1 * c2 + pc1 * s2, pc1 * c2 - s1 * s2
    sphi, pc3 = s12 * c3 + pc2 * s3, pc2 * c3 - s12 * s3
    return s1, pc1, s2, c2, s3, c3, s23, c23, s12, pc2, sphi, pc3


def gravity(g: Any, mu1: Any, pc1: Any, pc2: Any, pc3: Any) -> tuple[float, float, float]:
    """Link gravity G(θ) (A19-A21) [N m] from cos θ1, cos(θ1+θ2), cos φ."""
    g3 = g * mu1[2] * pc3
    g2 = g * mu1[1] * pc2 + g3
    return g * mu1[0] * pc1 + g2, g2, g3


def _coriolis(c: Any, s2: Any, s3: Any, c3: Any, s23: Any, c23: Any, e1: Any, e2: Any,
              e3: Any) -> tuple[float, ...]:
    # C(θ, θ̇) of Appendix A, corrected (ArmBeamModel.C), at the rates e: C11 … C32 (C33 = 0).
    l1, l2, l2g, l3g, m2, m3, rho, ell, s_rigid = (c[0], c[1], c[3], c[4], c[5], c[6], c[7],
                                                   c[8], c[17])
    wsum = e1 + e2 + e3
    kk = m2 * l2g + m3 * l2
    sp = rho * s_rigid
    rl = rho * ell
    lever = l1 * (e2 + e3) * c23 + l2 * e3 * c3
    c11 = (-kk * l1 * e2 * s2 - m3 * l1 * l3g * s23 * (e2 + e3) - m3 * l2 * l3g * e3 * s3
           + rl * (l1 * s23 + l2 * s3) * lever)
    c12 = (-kk * (e1 + e2) * l1 * s2 - m3 * wsum * l1 * l3g * s23 - m3 * l2 * l3g * e3 * s3
           - sp * wsum * l1 * s23 + rl * l2 * s3 * lever - rl * l2 * (e1 + e2) * c3 * l1 * s23
           + rl * l1 * l2 * e1 * c23 * s3)
    c13 = -(m3 * l3g + sp) * wsum * (l1 * s23 + l2 * s3)
    c21 = (kk * l1 * e1 * s2 + m3 * l1 * l3g * e1 * s23 - m3 * l2 * l3g * e3 * s3
           + sp * wsum * l1 * s23 + rl * l2 * c3 * (l1 * wsum * s23 + l2 * e3 * s3)
           - rl * l1 * l2 * e1 * c23 * s3)
    c22 = -(m3 * l3g - rl * l2 * c3) * l2 * e3 * s3
    c23_ = -(m3 * l3g + sp) * wsum * l2 * s3
    c31 = m3 * l1 * l3g * e1 * s23 + m3 * (e1 + e2) * l2 * l3g * s3 + sp * wsum * (l1 * s23
                                                                                  + l2 * s3)
    c32 = m3 * l2 * l3g * (e1 + e2) * s3 + sp * wsum * l2 * s3
    return c11, c12, c13, c21, c22, c23_, c31, c32


def joint_terms(c: Any, mu1: Any, p: Any, k: Any, damping: Any, beam_weight: bool, x: Any,
                tc: Any, ti: int, dc: Any, di: int, tau: Any, t: Any, rq: Any, ro: int) -> None:
    """
    Evaluate r of the paper form with the coefficients at θ_c (``ArmBeamModel._rhs_terms``).

    r at the state x (beam weight and damping included, not the floating-frame and stiffening
    terms) with the coefficients at θ_c = tc[ti:ti + 3], θ̇_c = dc[di:di + 3] and torque τ:
    the terms and r_θ into t (module docstring), r_q into rq[ro:ro + N]. The arrays of
    `unpack`: c (scalars), μ1, p, K, D and the beam-weight switch.
    """
    l1, l2, l3, g, m0, s1 = c[0], c[1], c[2], c[9], c[10], c[11]
    nm = p.shape[0]
    nd = 3 + nm
    _, pc1, s2, c2, s3, c3, s23, c23, _, pc2, sphi, pc3 = _trig(tc[ti], tc[ti + 1], tc[ti + 2])
    e1, e2, e3 = dc[di], dc[di + 1], dc[di + 2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    a3 = l3
    a2 = l2 * c3 + a3
    a1 = l1 * c23 + a2
    b2 = l2 * s3
    b1 = l1 * s23 + b2
    ad2 = -l2 * s3 * e3
    ad1 = -l1 * s23 * (e2 + e3) + ad2
    ald_v = ad1 * d1 + ad2 * d2
    pdq = 0.0
    pq = 0.0
    for j in range(nm):
        pdq += p[j] * x[nd + 3 + j]
        pq += p[j] * x[3 + j]
        rq[ro + j] = -ald_v * p[j] - k[j] * x[3 + j] - damping[j] * x[nd + 3 + j]
    c11, c12, c13, c21, c22, c23_, c31, c32 = _coriolis(c, s2, s3, c3, s23, c23, e1, e2, e3)
    # W(θ_c) θ̇_c.
    wa, wb = l1 * s23, l2 * s3
    wv1, wv2, wv3 = -wa * e2 - (wa + wb) * e3, wa * e1 - wb * e3, (wa + wb) * e1 + wb * e2
    g1, g2, g3 = gravity(g, mu1, pc1, pc2, pc3)
    rig_a, rig_1 = ald_v * m0, ald_v * s1
    r1 = tau[0] - g1 - (c11 * d1 + c12 * d2 + c13 * d3) - pdq * wv1 - (rig_a * a1 + rig_1)
    r2 = tau[1] - g2 - (c21 * d1 + c22 * d2 + c23_ * d3) - pdq * wv2 - (rig_a * a2 + rig_1)
    r3 = tau[2] - g3 - (c31 * d1 + c32 * d2) - pdq * wv3 - (rig_a * a3 + rig_1)
    axial = 0.0
    if beam_weight:
        # G_beam (notes 4.1) and the axial part of the weight g sin φ (p·q) on every joint.
        axial = g * sphi
        gc, gs = g * pc3, g * sphi * m0
        r1 -= gc * (m0 * a1 + s1) + gs * b1 - axial * pq
        r2 -= gc * (m0 * a2 + s1) + gs * b2 - axial * pq
        r3 -= gc * (m0 * a3 + s1) - axial * pq
        for j in range(nm):
            rq[ro + j] -= gc * p[j]
    t[0], t[1], t[2], t[3], t[4], t[5], t[6] = a1, a2, a3, b1, b2, ad1, ad2
    t[7], t[8], t[9], t[10], t[11], t[12], t[13], t[14] = c11, c12, c13, c21, c22, c23_, c31, c32
    t[15], t[16], t[17], t[18], t[19], t[20], t[21] = wv1, wv2, wv3, r1, r2, r3, axial
    t[22], t[23], t[24], t[25], t[26], t[27], t[28] = c2, c3, c23, pc3, s3, s23, sphi


def schur(c: Any, mu: Any, t: Any, c_aw: float, c_ww: float, c_bw: float, pg: float,
          hg: float, gg: float) -> None:
    """
    Write the adjugate and 1/det of the Schur complement S into t[30:37].

    S = M_θθ − M_θq M_θqᵀ/m_q (``ArmBeamModel._joint_mass_s``) with M_θq = α̃pᵀ + 1hᵀ + βgᵀ,
    p·g = pg, h·g = hg, g·g = gg (g = −H0q), and the mass coefficients c_aw, c_ww, c_bw of
    the extra terms: all zero for the paper kinematics.
    """
    m0, s1, jj, mq = c[10], c[11], c[12], c[13]
    a1, a2, a3, b1, b2 = t[0], t[1], t[2], t[3], t[4]
    c2, c3, c23 = t[22], t[23], t[24]
    c_aa, c_a1, c_11 = m0 - c[14], s1 + c_aw - c[15], jj + c_ww - c[16]
    c_b1, c_ab, cbb = c_bw - hg / mq, -pg / mq, m0 - gg / mq
    # The links in absolute angles: (M_links)_ij = Σ_{k≥i, l≥j} μ_kl cos(φ_k − φ_l).
    x12, x13, x23 = mu[1] * c2, mu[2] * c23, mu[4] * c3
    l23 = x23 + mu[5]
    l22 = mu[3] + 2.0 * x23 + mu[5]
    l13 = x13 + l23
    l12 = x12 + x13 + l22
    l11 = mu[0] + 2.0 * (x12 + x13) + l22
    e11 = (l11 + cbb * b1 * b1 + c_aa * a1 * a1 + 2.0 * (c_a1 * a1 + c_b1 * b1 + c_ab * a1 * b1)
           + c_11)
    e12 = (l12 + cbb * b1 * b2 + c_aa * a1 * a2 + c_a1 * (a1 + a2) + c_b1 * (b1 + b2)
           + c_ab * (a1 * b2 + b1 * a2) + c_11)
    e13 = l13 + c_aa * a1 * a3 + c_a1 * (a1 + a3) + c_b1 * b1 + c_ab * b1 * a3 + c_11
    e22 = (l22 + cbb * b2 * b2 + c_aa * a2 * a2 + 2.0 * (c_a1 * a2 + c_b1 * b2 + c_ab * a2 * b2)
           + c_11)
    e23 = l23 + c_aa * a2 * a3 + c_a1 * (a2 + a3) + c_b1 * b2 + c_ab * b2 * a3 + c_11
    e33 = mu[5] + c_aa * a3 * a3 + 2.0 * c_a1 * a3 + c_11
    k11, k12, k13 = e22 * e33 - e23 * e23, e13 * e23 - e12 * e33, e12 * e23 - e13 * e22
    t[30], t[31], t[32] = k11, k12, k13
    t[33], t[34], t[35] = e11 * e33 - e13 * e13, e12 * e13 - e11 * e23, e11 * e22 - e12 * e12
    t[36] = 1.0 / (e11 * k11 + e12 * k12 + e13 * k13)


def solve3(t: Any, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    """S⁻¹ q [rad/s²] by the adjugate in t[30:37]."""
    k11, k12, k13, k22, k23, k33, inv_det = t[30], t[31], t[32], t[33], t[34], t[35], t[36]
    return ((k11 * q1 + k12 * q2 + k13 * q3) * inv_det,
            (k12 * q1 + k22 * q2 + k23 * q3) * inv_det,
            (k13 * q1 + k23 * q2 + k33 * q3) * inv_det)


def solve(c: Any, p: Any, h: Any, t: Any, f1: float, f2: float, f3: float, fq: Any, fo: int,
          out: Any, offset: int) -> None:
    """
    Write M⁻¹ (f_θ, f_q) of the paper kinematics (M_θq = α̃pᵀ + 1hᵀ) into out.

    f_q = fq[fo:fo + N]; by the Schur complement in t (`schur`): θ̈ into
    out[offset:offset + 3], q̈ into out[offset + 3:offset + 3 + N] (which may be f_q itself).
    """
    mq = c[13]
    a1, a2, a3 = t[0], t[1], t[2]
    pr = 0.0
    hr = 0.0
    for j in range(p.shape[0]):
        pr += p[j] * fq[fo + j]
        hr += h[j] * fq[fo + j]
    pr /= mq
    hr /= mq
    dd1, dd2, dd3 = solve3(t, f1 - (a1 * pr + hr), f2 - (a2 * pr + hr), f3 - (a3 * pr + hr))
    out[offset], out[offset + 1], out[offset + 2] = dd1, dd2, dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3
    sdd = dd1 + dd2 + dd3
    for j in range(p.shape[0]):
        out[offset + 3 + j] = (fq[fo + j] - ald * p[j] - sdd * h[j]) / mq


def _rhs(c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any, damping: Any, beam_weight: bool,
         floating: bool, stiffening: bool, h0: Any, h1: Any, x: Any, tau: Any, t: Any,
         scratch: Any, out: Any) -> None:
    # ẋ = [θ̇, q̇, θ̈, q̈] of the plant (ArmBeamModel.rhs) into out (not aliasing x), the model
    # as `unpack` gives it; scratch: 3N floats (H0q, H1q, H0q̇).
    nm = p.shape[0]
    nd = 3 + nm
    ro = nd + 3
    joint_terms(c, mu1, p, k, damping, beam_weight, x, x, 0, x, nd, tau, t, out, ro)
    c_aw = c_ww = c_bw = pg = hg = gg = 0.0
    if floating or stiffening:
        c_aw, c_ww, c_bw, pg, hg, gg = _extra_terms(c, p, h, beam_weight, floating, stiffening,
                                                    h0, h1, x, t, scratch, out, ro)
    schur(c, mu, t, c_aw, c_ww, c_bw, pg, hg, gg)
    r1, r2, r3 = t[18], t[19], t[20]
    if stiffening:
        # M_θq ∋ βgᵀ: the g·r_q/m_q part of the Schur right-hand side.
        gr = 0.0
        for i in range(nm):
            gr -= scratch[i] * out[ro + i]
        gr /= c[13]
        r1, r2 = r1 - t[3] * gr, r2 - t[4] * gr
    solve(c, p, h, t, r1, r2, r3, out, ro, out, nd)
    if stiffening:
        bdd = (t[3] * out[nd] + t[4] * out[nd + 1]) / c[13]
        for j in range(nm):
            out[ro + j] += bdd * scratch[j]
    for i in range(nd):
        out[i] = x[nd + i]


def _extra_terms(c: Any, p: Any, h: Any, beam_weight: bool, floating: bool, stiffening: bool,
                 h0: Any, h1: Any, x: Any, t: Any, scratch: Any, rq: Any,
                 ro: int) -> tuple[float, float, float, float, float, float]:
    # ArmBeamModel._extra_terms at θ_c = θ: the floating-frame and stiffening terms of
    # T ∋ c_bw b w + ½ c_ww w² + c_aw a w + b gᵀq̇ (a = α̃·θ̇, b = β·θ̇, w = 1·θ̇; c_bw = −p·q,
    # c_ww = m_q q·q [floating frame], c_ww −= qᵀH1q, c_aw = −½qᵀH0q, g = −H0q [stiffening])
    # added to r_θ (t[18:21]) and r_q = rq[ro:ro + N]; returns c_aw, c_ww, c_bw and p·g, h·g,
    # g·g.
    l1, l2, g, mq = c[0], c[1], c[9], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    a1, a2, a3, b1, b2, ad1, ad2 = t[0], t[1], t[2], t[3], t[4], t[5], t[6]
    c3, c23, pc3, sphi = t[23], t[24], t[25], t[28]
    ald_v = ad1 * d1 + ad2 * d2
    a = a1 * d1 + a2 * d2 + a3 * d3
    b = b1 * d1 + b2 * d2
    w = d1 + d2 + d3
    bd2 = l2 * c3 * d3
    bed_v = (l1 * c23 * (d2 + d3) + bd2) * d1 + bd2 * d2
    # H0q, H1q, H0q̇ by columns (H0, H1 column-major).
    h0q, h1q, h0dq = scratch[:nm], scratch[nm:2 * nm], scratch[2 * nm:3 * nm]
    for i in range(nm):
        h0q[i] = h1q[i] = h0dq[i] = 0.0
    if stiffening:
        for j in range(nm):
            qj, dqj = x[3 + j], x[nd + 3 + j]
            for i in range(nm):
                h0q[i] += h0[nm * j + i] * qj
                h1q[i] += h1[nm * j + i] * qj
                h0dq[i] += h0[nm * j + i] * dqj
    pdq = pq = qq = qdq = qh0q = dqh1q = qh0dq = dqh0dq = gdq = pg = hg = gg = 0.0
    qh1q = 0.0
    for i in range(nm):
        qi, dqi = x[3 + i], x[nd + 3 + i]
        pdq += p[i] * dqi
        pq += p[i] * qi
        qq += qi * qi
        qdq += qi * dqi
        bias = 0.0
        if floating:
            bias = (b * w) * p[i] - (w * w * mq) * qi
        if stiffening:
            qh0q += qi * h0q[i]
            qh1q += qi * h1q[i]
            dqh1q += dqi * h1q[i]
            qh0dq += qi * h0dq[i]
            dqh0dq += dqi * h0dq[i]
            gdq -= h0q[i] * dqi
            pg -= p[i] * h0q[i]
            hg -= h[i] * h0q[i]
            gg += h0q[i] * h0q[i]
            if beam_weight:
                rq[ro + i] += (g * sphi) * h0q[i]
            bias += -h0q[i] * bed_v + (w * w) * h1q[i] + (a * w) * h0q[i]
        rq[ro + i] -= bias
    c_bw = c_ww = c_aw = dc_bw = dc_ww = dc_aw = dg_dq = 0.0
    if floating:
        c_bw, c_ww = -pq, mq * qq
        dc_bw, dc_ww = -pdq, 2.0 * mq * qdq
    hw = 0.0
    if stiffening:
        c_ww -= qh1q
        c_aw = -0.5 * qh0q
        dc_ww -= 2.0 * dqh1q
        dc_aw, dg_dq = -qh0dq, -dqh0dq
        if beam_weight:
            hw = 0.5 * g * pc3 * qh0q
    # Velocity terms on the joints: α̃ ċ_aw w + β(ċ_bw w + ġ·q̇) + 1(…) + c_aw w Wθ̇
    # + (c_bw w + g·q̇)(β̇ − ∇θ(β·θ̇)).
    ca, cb = l1 * c23, l2 * c3
    wb1, wb2, wb3 = ca * (d2 + d3) + cb * d3, cb * d3 - ca * d1, -ca * d1 - cb * (d1 + d2)
    ones = c_aw * ald_v + dc_ww * w + dc_bw * b + c_bw * bed_v + dc_aw * a - hw
    k_a, k_b, k_w, k_wb = dc_aw * w, dc_bw * w + dg_dq, c_aw * w, c_bw * w + gdq
    t[18] -= a1 * k_a + b1 * k_b + ones + k_w * t[15] + k_wb * wb1
    t[19] -= a2 * k_a + b2 * k_b + ones + k_w * t[16] + k_wb * wb2
    t[20] -= a3 * k_a + ones + k_w * t[17] + k_wb * wb3
    return c_aw, c_ww, c_bw, pg, hg, gg


def _energy(c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any, beam_weight: bool,
            floating: bool, stiffening: bool, h0: Any, h1: Any, x: Any) -> float:
    # ArmBeamModel.energy: T = ½ẋᵀM(x)ẋ in the scalars a = α̃·θ̇, b = β·θ̇, w = 1·θ̇ (M_θθ =
    # M_links + m0(α̃α̃ᵀ + ββᵀ) + S1(α̃1ᵀ + 1α̃ᵀ) + J 11ᵀ, M_θq = α̃pᵀ + 1hᵀ, M_qq = m_q I, and
    # c_bw b w + ½ c_ww w² + c_aw a w + b g·q̇ with the extra terms); U = link gravity
    # + ½ΣK_j q_j² (+ the weight: ρK g ∫R_y dr, − ½ g sin φ qᵀH0q with stiffening).
    l1, l2, l3, g, m0, s1, jj, mq = c[0], c[1], c[2], c[9], c[10], c[11], c[12], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    s1_, _, _, c2, s3, c3, s23, c23, s12, _, sphi, pc3 = _trig(x[0], x[1], x[2])
    a3 = l3
    a2 = l2 * c3 + a3
    a1 = l1 * c23 + a2
    b2 = l2 * s3
    b1 = l1 * s23 + b2
    x12, x13, x23 = mu[1] * c2, mu[2] * c23, mu[4] * c3
    links = (mu[0] * d1 * d1 + mu[3] * (d1 + d2) ** 2 + mu[5] * (d1 + d2 + d3) ** 2
             + 2.0 * (x12 * d1 * (d1 + d2) + x13 * d1 * (d1 + d2 + d3)
                      + x23 * (d1 + d2) * (d1 + d2 + d3)))
    a = a1 * d1 + a2 * d2 + a3 * d3
    b = b1 * d1 + b2 * d2
    w = d1 + d2 + d3
    pdq = hdq = dqdq = strain = pq = qq = qh0q = qh1q = gdq = 0.0
    for i in range(nm):
        qi, dqi = x[3 + i], x[nd + 3 + i]
        pdq += p[i] * dqi
        hdq += h[i] * dqi
        dqdq += dqi * dqi
        strain += k[i] * qi * qi
        pq += p[i] * qi
        qq += qi * qi
        if stiffening:
            h0q = 0.0
            h1q = 0.0
            for j in range(nm):
                h0q += h0[i + nm * j] * x[3 + j]
                h1q += h1[i + nm * j] * x[3 + j]
            qh0q += qi * h0q
            qh1q += qi * h1q
            gdq -= h0q * dqi
    c_bw = c_ww = c_aw = 0.0
    if floating:
        c_bw, c_ww = -pq, mq * qq
    if stiffening:
        c_ww -= qh1q
        c_aw = -0.5 * qh0q
    kinetic = (0.5 * (links + m0 * (a * a + b * b) + jj * w * w + mq * dqdq) + s1 * a * w
               + a * pdq + w * hdq + c_bw * b * w + 0.5 * c_ww * w * w + c_aw * a * w
               + b * gdq)
    potential = g * (mu1[0] * s1_ + mu1[1] * s12 + mu1[2] * sphi) + 0.5 * strain
    if beam_weight:
        p3y = l1 * s1_ + l2 * s12 + l3 * sphi
        potential += g * (m0 * p3y + s1 * sphi + pc3 * pq)
        if stiffening:
            potential -= 0.5 * g * sphi * qh0q
    result: float = kinetic + potential
    return result


def root_loads(c: Any, p: Any, h: Any, beam_weight: bool, floating: bool, stiffening: bool,
               x: Any, t: Any, acc: Any, offset: int) -> tuple[float, float]:
    """
    Return EI u''(0) [N m] and EI u'''(0) [N] by force summation (``ArmBeamModel.root_loads``).

    With the coefficients in t (at θ_c), the state's rates as θ̇_c and θ̈, q̈ in
    acc[offset:] (notes 4.1, 5.3).
    """
    l1, l2, g, m0, s1, jj, ell = c[0], c[1], c[9], c[10], c[11], c[12], c[8]
    nm = p.shape[0]
    nd = 3 + nm
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    dd1, dd2, dd3 = acc[offset], acc[offset + 1], acc[offset + 2]
    a1, a2, a3, b1, b2 = t[0], t[1], t[2], t[3], t[4]
    c3, c23, pc3, s3, s23, sphi = t[23], t[24], t[25], t[26], t[27], t[28]
    ad2 = -l2 * s3 * d3
    ald_v = (-l1 * s23 * (d2 + d3) + ad2) * d1 + ad2 * d2
    al_acc = a1 * dd1 + a2 * dd2 + a3 * dd3
    w_acc = dd1 + dd2 + dd3
    pdd = hdd = pq = hq = 0.0
    for j in range(nm):
        pdd += p[j] * acc[offset + 3 + j]
        hdd += h[j] * acc[offset + 3 + j]
        pq += p[j] * x[3 + j]
        hq += h[j] * x[3 + j]
    shear = m0 * al_acc + s1 * w_acc + m0 * ald_v + pdd
    moment = s1 * al_acc + jj * w_acc + s1 * ald_v + hdd
    w = d1 + d2 + d3
    if floating:
        b = b1 * d1 + b2 * d2
        shear += m0 * w * b - w * w * pq
        moment += s1 * w * b - w * w * hq
    if beam_weight:
        shear += m0 * g * pc3
        moment += s1 * g * pc3
    if stiffening:
        # ∫N u' dr with N = ρK[½(l² − r²)φ̇² − (l − r)(a_e + g sin φ)].
        bd2 = l2 * c3 * d3
        bed_v = (l1 * c23 * (d2 + d3) + bd2) * d1 + bd2 * d2
        a_e = b1 * dd1 + b2 * dd2 + bed_v - w * (a1 * d1 + a2 * d2 + a3 * d3)
        if beam_weight:
            a_e += g * sphi
        moment += w * w * hq / ell - a_e * pq
    return -moment, shear


def _finish_period(x: Any, tau: Any, th1: Any, th2: Any, th3: Any, info: Any) -> bool:
    # info[0] = 1 if x is finite (else 0), info[1] = τ·(θ(t+dt) − θ(t)), the exact work of
    # the held torque over the period; returns whether x is finite.
    finite = True
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            finite = False
    info[1] = tau[0] * (x[0] - th1) + tau[1] * (x[1] - th2) + tau[2] * (x[2] - th3)
    info[0] = 1.0 if finite else 0.0
    return finite


def _work_views(work: Any, size: int) -> tuple[Any, ...]:
    # work = [h, n, k1, k2, k3, k4, y, scratch (3N), terms]: PeriodKernel's buffer.
    nm = size // 2 - 3
    s = 2 + 5 * size
    return (work[2:2 + size], work[2 + size:2 + 2 * size], work[2 + 2 * size:2 + 3 * size],
            work[2 + 3 * size:2 + 4 * size], work[2 + 4 * size:s], work[s:s + 3 * nm],
            work[s + 3 * nm:s + 3 * nm + TERMS_SIZE])


def advance_period(consts: Any, work: Any, x: Any, tau: Any, info: Any) -> None:
    """
    Advance x in place by one period: n RK4 sub-steps of h, then the blow-up bookkeeping.

    work: `PeriodKernel.work` ([h, n, …]); τ held. info = [status, τ·Δθ, E(x)]: status 1
    finite, 0 not finite, −1 τ not finite (x untouched); E only for a finite state.
    """
    for i in range(3):
        if not np.isfinite(tau[i]):
            info[0] = -1.0
            return
    c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1 = unpack(consts)
    h, substeps = work[0], int(work[1])
    size = x.shape[0]
    k1, k2, k3, k4, y, scratch, t = _work_views(work, size)
    th1, th2, th3 = x[0], x[1], x[2]
    for _ in range(substeps):
        _rhs(c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1, x, tau,
             t, scratch, k1)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k1[i]
        _rhs(c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1, y, tau,
             t, scratch, k2)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k2[i]
        _rhs(c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1, y, tau,
             t, scratch, k3)
        for i in range(size):
            y[i] = x[i] + h * k3[i]
        _rhs(c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1, y, tau,
             t, scratch, k4)
        for i in range(size):
            x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    if _finish_period(x, tau, th1, th2, th3, info):
        info[2] = _energy(c, mu, mu1, p, hv, k, beam_weight, floating, stiffening, h0, h1, x)


def _energy_packed(consts: Any, x: Any) -> float:
    c, mu, mu1, p, h, k, _, beam_weight, floating, stiffening, h0, h1 = unpack(consts)
    result: float = _energy(c, mu, mu1, p, h, k, beam_weight, floating, stiffening, h0, h1, x)
    return result


def root_loads_packed(consts: Any, work: Any, x: Any, tau: Any) -> tuple[float, float]:
    """Return the root loads under τ (`root_loads`), θ̈ and q̈ of `_rhs` into work."""
    c, mu, mu1, p, h, k, damping, beam_weight, floating, stiffening, h0, h1 = unpack(consts)
    acc, _, _, _, _, scratch, t = _work_views(work, x.shape[0])
    _rhs(c, mu, mu1, p, h, k, damping, beam_weight, floating, stiffening, h0, h1, x, tau, t,
         scratch, acc)
    result: tuple[float, float] = root_loads(c, p, h, beam_weight, floating, stiffening, x, t,
                                             acc, x.shape[0] // 2)
    return result


def _rhs_packed(consts: Any, x: Any, tau: Any, work: Any, out: Any) -> None:
    c, mu, mu1, p, h, k, damping, beam_weight, floating, stiffening, h0, h1 = unpack(consts)
    _, _, _, _, _, scratch, t = _work_views(work, x.shape[0])
    _rhs(c, mu, mu1, p, h, k, damping, beam_weight, floating, stiffening, h0, h1, x, tau, t,
         scratch, out)


def available() -> bool:
    """Whether numba can be imported (the capability the compiled kernels need)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


#: Values of ``sim.kernels`` (flexbeam_msgs_py.params.schema).
KERNEL_CHOICES = ('auto', 'compiled', 'numpy')
_FALLBACKS_SAID: set[str] = set()


def use_compiled(kernels: str, unsupported: str | None = None, what: str = 'kernels') -> bool:
    """
    Decide whether a component (``what``, for the messages) runs its compiled kernel.

    ``kernels`` (``sim.kernels``): ``auto``, compiled when numba is importable and
    ``unsupported`` is None (else the reason it is not), else numpy, saying why once per
    reason on stderr; ``compiled``, the compiled kernel or a one-line `ParameterError`;
    ``numpy``. `ParameterError` also for an unknown value.
    """
    if kernels not in KERNEL_CHOICES:
        msg = f'parameter sim.kernels: expected auto, compiled or numpy, got {kernels!r}'
        raise ParameterError(msg)
    if kernels == 'numpy':
        return False
    reason = unsupported if available() else 'numba is not installed (extra "fast")'
    if reason is None:
        return True
    if kernels == 'compiled':
        msg = f'parameter sim.kernels: compiled {what} unavailable: {reason}'
        raise ParameterError(msg)
    if reason not in _FALLBACKS_SAID:
        _FALLBACKS_SAID.add(reason)
        print(f'flexbeam: sim.kernels auto: numpy {what}: {reason}', file=sys.stderr)
    return False


_COMPILED: dict[str, Any] = {}
_ENTRY_POINTS: dict[str, Any] = {}
# Explicit signatures: compiled (or loaded from the cache) once, and called through their
# entry points, which skip numba's per-call type dispatch (≈ 0.5 µs of a ≈ 6 µs period).
_F64 = 'float64[::1]'
_SIGNATURES = {
    'advance_period': f'void({_F64}, {_F64}, {_F64}, float64[:], {_F64})',
    '_energy_packed': f'float64({_F64}, {_F64})',
    'root_loads_packed': f'UniTuple(float64, 2)({_F64}, {_F64}, {_F64}, {_F64})',
}


def drop_stale_cache(module_file: str, *inlined: str) -> None:
    """
    Delete numba's cache of ``module_file`` when it or a file its kernels inline has changed.

    numba keys a cached function by its own file's time stamp only ("cache invalidation fails
    to recognize changes in functions defined in a different file", numba's docs; issue
    #1833): after an edit of an inlined module alone it would load the old machine code
    (measured: the compiled loop then differed from the Python loop by 1e-18). A digest of the
    sources, kept beside the cache, says when to delete it.
    """
    files = [Path(module_file), *map(Path, inlined)]
    digest = hashlib.sha256(b''.join(path.read_bytes() for path in files)).hexdigest()
    cache = files[0].parent / '__pycache__'
    stamp = cache / f'{files[0].stem}.sources.sha256'
    with contextlib.suppress(OSError):
        if stamp.read_text(encoding='ascii') == digest:
            return
    for cached in cache.glob(f'{files[0].stem}.*.nb[ic]'):
        cached.unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # a read-only install: numba caches elsewhere
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest, encoding='ascii')


def compile_kernels() -> dict[str, Any]:
    """
    Compile (or load from numba's cache) this module's functions; needs numba.

    Rebinds the module's functions to their compiled forms, so that compiled callers here
    and in other modules (the observer's kernel, the compiled loop) call compiled code. numpy's
    error model: a division by zero gives inf/NaN (then reported by the finiteness checks),
    and the divisions lose their zero tests.
    """
    if not _COMPILED:
        from numba import njit

        # The model terms inline (numba IR): one function per entry point, whose reference
        # counts and array views the compiler then prunes (called, they cost ≈ 2× a period).
        terms = ('unpack', '_trig', 'gravity', '_coriolis', 'joint_terms', 'schur', 'solve3',
                 'solve', '_extra_terms', '_rhs', '_energy', 'root_loads', '_finish_period',
                 '_work_views')
        python = {name: globals()[name] for name in (*terms, '_rhs_packed', *_SIGNATURES)}
        for name in terms:
            globals()[name] = _COMPILED[name] = njit(cache=True, error_model='numpy',
                                                     inline='always')(python[name])
        globals()['_rhs_packed'] = _COMPILED['_rhs_packed'] = njit(
            cache=True, error_model='numpy')(python['_rhs_packed'])
        # The entry points: compiled once, for their signatures only (the compiled loop calls
        # them with those types too), and called from Python through their entry points.
        for name, signature in _SIGNATURES.items():
            dispatcher = njit(signature, cache=True, error_model='numpy')(python[name])
            globals()[name] = _COMPILED[name] = dispatcher
            overload = dispatcher.overloads[dispatcher.signatures[0]]
            _ENTRY_POINTS[name] = getattr(overload, 'entry_point', dispatcher)
    return _COMPILED


def _work_size(model: ArmBeamModel) -> int:
    return 2 + 5 * model.n_state + 3 * model.n_modes + TERMS_SIZE


def rhs_function(model: ArmBeamModel) -> Callable[[FloatArray, FloatArray], FloatArray]:
    """Compiled ẋ = f(x, τ) of the model (as ``model.rhs``); needs numba."""
    rhs = compile_kernels()['_rhs_packed']
    consts = packed_constants(model)
    work = np.zeros(_work_size(model))

    def f(x: FloatArray, tau: FloatArray) -> FloatArray:
        out = np.empty(x.shape[0])
        rhs(consts, np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(tau, dtype=float),
            work, out)
        return out

    return f


class PeriodKernel:
    """
    The compiled plant computations of one model (any switches): RK4 period, energy, root loads.

    ``consts``: `packed_constants` of the model; ``work``: the kernel's buffer [h, n, the RK4
    stages, 3N scratch, the terms array]. ``advance(x, τ, info)``: n RK4 sub-steps of h [s]
    (`set_substeps`) with τ [N m] held, x updated in place, then ``info[:] = [status, τ·Δθ [J],
    E(x) [J]]`` (status 1: x finite; 0: not finite; −1: τ not finite, x untouched; E only when
    status is 1). x and info (3,) must be C-contiguous float64 arrays, τ a float64 array of
    shape (3,): the compiled entry point does not check (`Plant.step` guarantees it).
    """

    def __init__(self, model: ArmBeamModel) -> None:
        compile_kernels()
        self.consts = packed_constants(model)
        self.work = np.zeros(_work_size(model))
        self.advance: Callable[[FloatArray, FloatArray, FloatArray], None] = (
            functools.partial(_ENTRY_POINTS['advance_period'], self.consts, self.work))
        self._energy = functools.partial(_ENTRY_POINTS['_energy_packed'], self.consts)
        self._loads = functools.partial(_ENTRY_POINTS['root_loads_packed'], self.consts,
                                       self.work)

    def set_substeps(self, h: float, substeps: int) -> None:
        """Set the RK4 sub-step h [s] and the number n of sub-steps of `advance`."""
        self.work[0], self.work[1] = float(h), float(int(substeps))

    def __call__(self, x: FloatArray, tau: FloatArray, h: float,
                 substeps: int) -> FloatArray:
        """
        Return x(t + n h) after n RK4 sub-steps of h [s] with τ [N m] held (x unchanged).

        Sets the sub-steps of `advance` to h, n.

        Raises
        ------
        ValueError
            τ is not finite.
        """
        y = np.array(x, dtype=np.float64)
        info = np.zeros(3)
        self.set_substeps(h, substeps)
        self.advance(y, np.ascontiguousarray(tau, dtype=np.float64), info)
        if info[0] < 0.0:
            msg = f'tau: expected 3 finite numbers, got {tau!r}'
            raise ValueError(msg)
        return y

    def energy(self, x: FloatArray) -> float:
        """Total mechanical energy T + U [J] of state x (as ``ArmBeamModel.energy``)."""
        return float(self._energy(np.ascontiguousarray(x, dtype=np.float64)))

    def root_loads(self, x: FloatArray, tau: FloatArray) -> tuple[float, float]:
        """
        EI u''(t, 0) [N m] and EI u'''(t, 0) [N] of state x under τ [N m], force summation.

        As ``ArmBeamModel.root_loads(x, *accelerations(x, τ))`` (notes 4.1, 5.3).
        """
        moment, shear = self._loads(np.ascontiguousarray(x, dtype=np.float64),
                                         np.ascontiguousarray(tau, dtype=np.float64))
        return float(moment), float(shear)


def period_kernel(model: ArmBeamModel, kernels: str = 'auto') -> PeriodKernel | None:
    """
    Return the compiled computations of the model, or None for the numpy path (`use_compiled`).

    Callable as ``step(x, τ, h, n) -> x(t + n h)``. Compiles (or loads the cache) here, not
    inside the first real-time period.
    """
    if not use_compiled(kernels, what='plant'):
        return None
    return PeriodKernel(model)

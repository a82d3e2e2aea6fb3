"""Optional compiled (numba) kernel of the plant's RK4 period, every model switch.

`ArmBeamModel.rhs` is the reference; this module evaluates the same right-hand side
(``accelerations`` with θ_c = θ, θ̇_c = θ̇: eq. 11 with F by force summation, the 3×3 Schur
complement of M_qq = m_q I, link gravity, and the beam weight and modal damping when switched
on) in compiled scalar code, and runs the n RK4 sub-steps of one period in one call. A Python
call of ``rhs`` costs ≈ 28 µs; at N = 8 one period needs 16 of them (docs/performance.md),
so only compiled code reaches the real-time factors of issue 7.

The floating-frame terms (the φ̇ A_e forcing and −φ̇² u softening the paper drops, eq. 12) and
geometric stiffening (H0, H1), alone or together, with or without weight and damping, have a
right-hand side of their own, `_rhs_full_scalar` (``_extra_terms`` and the g(q) = −H0q path of
``accelerations``: the Schur complement gains β terms), with the energy's extra terms
(`_energy_full_scalar`) and the root loads' brackets (`_root_loads_full_scalar`). They cost
3 N² multiply-adds more per right-hand side (H0q, H1q, H0q̇). The packed constants select
it: their switches word (1 weight + 2 floating frame + 4 stiffening) and, for these models,
H0 and H1 after the modal vectors. `_advance_period` enters `_advance_full_period` at its top
when the switches ask for it, so its own code (the paper model's, whose numbers are unchanged
bit for bit) and every caller of it (the compiled closed loop too) need no other change.

The plant's hot path is `PeriodKernel.advance`: one call per period does the sub-steps in
place on the plant's state, checks τ and the new state for finiteness, and returns the work of
the held torque τ·Δθ and the energy E(x) (``ArmBeamModel.energy``) for the blow-up monitor,
with no allocation. It is called through the entry point of its one explicit signature, which
skips numba's type dispatch; the caller guarantees the types (`flexbeam_sim.plant.Plant.step`).
`PeriodKernel.root_loads` gives EI u''(t, 0) and EI u'''(t, 0) (``ArmBeamModel.root_loads``)
for the runner's per-period summary.

It is used by `flexbeam_sim.integrators.FixedStepIntegrator` whenever numba is installed
(extra ``fast``); otherwise the integrator runs the numpy path. ``FLEXBEAM_COMPILED=0``
disables it. The kernel is checked against ``ArmBeamModel.rhs``, ``energy`` and
``root_loads`` in ``tests/sim/test_compiled_kernel.py`` (paper kinematics) and
``tests/sim/test_compiled_full_model.py`` (floating frame, stiffening). `period_kernel`
compiles at construction (``cache=True``: once per machine; later processes load the cache
in ≈ 1-1.5 s CPU including ``import numba``), the paper and the full model's code together,
one compiled set for every model: ≈ 41 s CPU / 52-65 s wall on the loaded team machine,
where the paper-only kernel took ≈ 17 s CPU (the full right-hand side is compiled into
`_advance_period`, `_root_loads_packed` and `_rhs_packed`).

The scalar model terms of both compiled kernels live here, once (`model_terms`, inlined into
each caller): the trigonometric set-up, α̃(θ) and β(θ), α̃̇, C(θ, θ̇) of Appendix A (corrected),
W(θ)θ̇, G(θ), the joint rows of the right-hand side and the beam weight on them, the links'
mass matrix, the adjugate of the 3×3 Schur complement and its solve, and the force summation
at the root. `flexbeam_sim.model.compiled_observer` imports them from this module.
`_rhs_scalar(x, τ, c, μ, μ1, p, h, K, damping, beam_weight, out)`: ``out`` must not alias x
(the joint right-hand side is kept in its q̈ slots); the same for `_rhs_full_scalar`, whose
extra arguments are the floating-frame and stiffening switches, H0, H1 and a scratch of 3N
floats (the tail of `PeriodKernel`'s work buffer).
"""

from __future__ import annotations

from collections.abc import Callable
import functools
import os
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]

# Layout of the scalar constants vector handed to the kernel.
_SCALARS = ('L1', 'L2', 'L3', 'L2g', 'L3g', 'm2', 'm3', 'rho', 'l', 'g', 'm0', 'S1', 'J',
            'm_q', '_pp', '_ph', '_hh', '_S_rigid')


# Model terms shared by the compiled kernels (this module's and the observer's,
# `flexbeam_sim.model.compiled_observer`), in the operation order of ArmBeamModel: each is
# written once here and compiled inline into its callers (`_helpers`), so the callers' numbers
# are those of the scalar code they replace, bit for bit.

def _trig_scalar(t1: Any, t2: Any, t3: Any) -> tuple[float, ...]:
    # sin/cos of θ1, θ2, θ3 and of θ2+θ3, θ1+θ2, φ = θ1+θ2+θ3: six calls, the sums by the
    # addition theorems (the calls are a fifth of the cost of the right-hand side).
    s1_, pc1 = np.sin(t1), np.cos(t1)
    s2, s3 = np.sin(t2), np.sin(t3)
    c2, c3 = np.cos(t2), np.cos(t3)
    s23, c23 = s2 * c3 + c2 * s3, c2 * c3 - s2 * s3
    s12, pc2 = s1_ * c2 + pc1 * s2, pc1 * c2 - s1_ * s2
    sphi, pc3 = s12 * c3 + pc2 * s3, pc2 * c3 - s12 * s3
    return s1_, pc1, s2, c2, s3, c3, s23, c23, s12, pc2, sphi, pc3


def _alpha_scalar(l1: Any, l2: Any, l3: Any, s3: Any, c3: Any, s23: Any,
                  c23: Any) -> tuple[float, ...]:
    # α̃(θ) (components 1-3) and β(θ) (components 1-2; the third is 0) [m].
    a3 = l3
    a2 = l2 * c3 + a3
    a1 = l1 * c23 + a2
    b2 = l2 * s3
    b1 = l1 * s23 + b2
    return a1, a2, a3, b1, b2


def _alpha_dot_scalar(l1: Any, l2: Any, s3: Any, s23: Any, w2: Any,
                      w3: Any) -> tuple[float, float]:
    # dα̃/dt at θ with the rates w (components 1-2; the third is 0) [m/s].
    ad2 = -l2 * s3 * w3
    ad1 = -l1 * s23 * (w2 + w3) + ad2
    return ad1, ad2


def _coriolis_scalar(c: Any, s2: Any, s3: Any, c3: Any, s23: Any, c23: Any, e1: Any, e2: Any,
                     e3: Any) -> tuple[float, ...]:
    # C(θ, θ̇) of Appendix A, corrected (ArmBeamModel._C_s), at the rates e: C11 … C32 (C33
    # is 0).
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
    c13 = -m3 * l1 * l3g * wsum * s23 - m3 * l2 * l3g * wsum * s3 - sp * wsum * (l1 * s23
                                                                                + l2 * s3)
    c21 = (kk * l1 * e1 * s2 + m3 * l1 * l3g * e1 * s23 - m3 * l2 * l3g * e3 * s3
           + sp * wsum * l1 * s23 + rl * l2 * c3 * (l1 * wsum * s23 + l2 * e3 * s3)
           - rl * l1 * l2 * e1 * c23 * s3)
    c22 = -(m3 * l3g - rl * l2 * c3) * l2 * e3 * s3
    c23_ = -m3 * l2 * l3g * wsum * s3 - sp * wsum * l2 * s3
    c31 = m3 * l1 * l3g * e1 * s23 + m3 * (e1 + e2) * l2 * l3g * s3 + sp * wsum * (l1 * s23
                                                                                  + l2 * s3)
    c32 = m3 * l2 * l3g * (e1 + e2) * s3 + sp * wsum * l2 * s3
    return c11, c12, c13, c21, c22, c23_, c31, c32


def _w_rate_scalar(l1: Any, l2: Any, s3: Any, s23: Any, e1: Any, e2: Any,
                   e3: Any) -> tuple[float, float, float]:
    # W(θ) θ̇ at the rates e [m/s].
    wa = l1 * s23
    wb = l2 * s3
    return -wa * e2 - (wa + wb) * e3, wa * e1 - wb * e3, (wa + wb) * e1 + wb * e2


def _gravity_scalar(g: Any, mu1: Any, pc1: Any, pc2: Any,
                    pc3: Any) -> tuple[float, float, float]:
    # Link gravity G(θ) [N m] from cos θ1, cos(θ1+θ2), cos φ.
    g3 = g * mu1[2] * pc3
    g2 = g * mu1[1] * pc2 + g3
    g1 = g * mu1[0] * pc1 + g2
    return g1, g2, g3


def _residual_scalar(tau_i: Any, g_i: Any, ci1: Any, ci2: Any, ci3: Any, d1: Any, d2: Any,
                     d3: Any, pdq: Any, wv_i: Any, rig_a: Any, a_i: Any, rig_1: Any) -> float:
    # Joint row i of the right-hand side [N m]: τ_i − G_i − (C θ̇)_i − (p·q̇)(W θ̇)_i
    # − (m0 α̃_i + S1) α̃̇·θ̇ (rig_a = m0 α̃̇·θ̇, rig_1 = S1 α̃̇·θ̇).
    result: float = (tau_i - g_i - (ci1 * d1 + ci2 * d2 + ci3 * d3) - pdq * wv_i
                     - (rig_a * a_i + rig_1))
    return result


def _weight_scalar(gc: Any, gs: Any, m0: Any, s1: Any, a_i: Any, b_i: Any) -> float:
    # Beam weight on joint row i without its axial part [N m]: gc (m0 α̃_i + S1) + gs β_i
    # with gc = g cos φ, gs = g m0 sin φ.
    result: float = gc * (m0 * a_i + s1) + gs * b_i
    return result


def _link_mass_scalar(mu: Any, c2: Any, c3: Any, c23: Any) -> tuple[float, ...]:
    # The links' mass matrix from μ [kg m²]: L11, L12, L13, L22, L23, L33.
    a12, a13, a23 = mu[1] * c2, mu[2] * c23, mu[4] * c3
    l33 = mu[5]
    l23 = a23 + mu[5]
    l22 = mu[3] + 2.0 * a23 + mu[5]
    l13 = a13 + l23
    l12 = a12 + a13 + l22
    l11 = mu[0] + 2.0 * (a12 + a13) + l22
    return l11, l12, l13, l22, l23, l33


def _schur_adjugate_scalar(c: Any, mu: Any, c2: Any, c3: Any, c23: Any, a1: Any, a2: Any,
                           a3: Any, b1: Any, b2: Any) -> tuple[float, ...]:
    # Adjugate k11 k12 k13 k22 k23 k33 and 1/det of the 3×3 Schur complement M_θθ − M_θq
    # M_θqᵀ/m_q (ArmBeamModel._joint_mass_s with m0 − p·p/m_q, S1 − p·h/m_q, J − h·h/m_q).
    m0, s1, jj, pp, ph, hh = c[10], c[11], c[12], c[14], c[15], c[16]
    c_aa, c_a1, c_11 = m0 - pp, s1 - ph, jj - hh
    l11, l12, l13, l22, l23, l33 = _link_mass(mu, c2, c3, c23)
    b3 = 0.0
    e11 = l11 + m0 * b1 * b1 + c_aa * a1 * a1 + c_a1 * (a1 + a1) + c_11
    e12 = l12 + m0 * b1 * b2 + c_aa * a1 * a2 + c_a1 * (a1 + a2) + c_11
    e13 = l13 + m0 * b1 * b3 + c_aa * a1 * a3 + c_a1 * (a1 + a3) + c_11
    e22 = l22 + m0 * b2 * b2 + c_aa * a2 * a2 + c_a1 * (a2 + a2) + c_11
    e23 = l23 + m0 * b2 * b3 + c_aa * a2 * a3 + c_a1 * (a2 + a3) + c_11
    e33 = l33 + m0 * b3 * b3 + c_aa * a3 * a3 + c_a1 * (a3 + a3) + c_11
    k11, k12, k13 = e22 * e33 - e23 * e23, e13 * e23 - e12 * e33, e12 * e23 - e13 * e22
    k22, k23, k33 = e11 * e33 - e13 * e13, e12 * e13 - e11 * e23, e11 * e22 - e12 * e12
    return k11, k12, k13, k22, k23, k33, 1.0 / (e11 * k11 + e12 * k12 + e13 * k13)


def _solve3_scalar(k11: Any, k12: Any, k13: Any, k22: Any, k23: Any, k33: Any, inv_det: Any,
                   q1: Any, q2: Any, q3: Any) -> tuple[float, float, float]:
    # θ̈ [rad/s²] from the Schur complement's adjugate and the reduced joint forces q [N m].
    return ((k11 * q1 + k12 * q2 + k13 * q3) * inv_det,
            (k12 * q1 + k22 * q2 + k23 * q3) * inv_det,
            (k13 * q1 + k23 * q2 + k33 * q3) * inv_det)


def _projections_scalar(p: Any, h: Any, v: Any, start: Any) -> tuple[float, float]:
    # p·v and h·v over the N entries of v from ``start`` (modal forces or accelerations).
    pv = 0.0
    hv = 0.0
    for j in range(p.shape[0]):
        pv += p[j] * v[start + j]
        hv += h[j] * v[start + j]
    return pv, hv


def _root_scalar(c: Any, p: Any, h: Any, a1: Any, a2: Any, a3: Any, dd1: Any, dd2: Any,
                 dd3: Any, ald_v: Any, acc: Any, start: Any) -> tuple[float, float]:
    # Force summation at the root without the weight (notes 4.1, 5.3), θ̈ = dd, q̈ = acc from
    # ``start``: EI u'''(0) [N] = m0 α̃·θ̈ + S1 Σθ̈ + m0 α̃̇·θ̇ + p·q̈ and −EI u''(0) [N m]
    # = S1 α̃·θ̈ + J Σθ̈ + S1 α̃̇·θ̇ + h·q̈.
    m0, s1, jj = c[10], c[11], c[12]
    al_acc = a1 * dd1 + a2 * dd2 + a3 * dd3
    w_acc = dd1 + dd2 + dd3
    pdd, hdd = _projections(p, h, acc, start)
    return (m0 * al_acc + s1 * w_acc + m0 * ald_v + pdd,
            s1 * al_acc + jj * w_acc + s1 * ald_v + hdd)


def _rhs_scalar(x: Any, tau: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any,
                damping: Any, beam_weight: bool, out: Any) -> None:
    # Same terms, same order as ArmBeamModel._rhs_terms / accelerations (gv is None path).
    l1, l2, l3, g, m0, s1, mq = c[0], c[1], c[2], c[9], c[10], c[11], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    t1, t2, t3 = x[0], x[1], x[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    _, pc1, s2, c2, s3, c3, s23, c23, _, pc2, sphi, pc3 = _trig(t1, t2, t3)
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    ad1, ad2 = _alpha_dot(l1, l2, s3, s23, d2, d3)
    ald_v = ad1 * d1 + ad2 * d2
    pdq = 0.0
    for j in range(nm):
        pdq += p[j] * x[nd + 3 + j]
    c11, c12, c13, c21, c22, c23_, c31, c32 = _coriolis(c, s2, s3, c3, s23, c23, d1, d2, d3)
    wv1, wv2, wv3 = _w_rate(l1, l2, s3, s23, d1, d2, d3)
    g1, g2, g3 = _gravity(g, mu1, pc1, pc2, pc3)
    rig_a, rig_1 = ald_v * m0, ald_v * s1
    r1 = _residual(tau[0], g1, c11, c12, c13, d1, d2, d3, pdq, wv1, rig_a, a1, rig_1)
    r2 = _residual(tau[1], g2, c21, c22, c23_, d1, d2, d3, pdq, wv2, rig_a, a2, rig_1)
    r3 = _residual(tau[2], g3, c31, c32, 0.0, d1, d2, d3, pdq, wv3, rig_a, a3, rig_1)
    # r_q lives in the q̈ slots of ``out`` (no allocation per call; ``out`` must not alias x).
    r_q = out[nd + 3:]
    for j in range(nm):
        r_q[j] = -ald_v * p[j] - k[j] * x[3 + j]
        r_q[j] -= damping[j] * x[nd + 3 + j]
    if beam_weight:
        gc, gs = g * pc3, g * sphi * m0
        pq = 0.0
        for j in range(nm):
            pq += p[j] * x[3 + j]
        axial = g * sphi * pq
        r1 = r1 - _weight(gc, gs, m0, s1, a1, b1) + axial
        r2 = r2 - _weight(gc, gs, m0, s1, a2, b2) + axial
        r3 = r3 - _weight(gc, gs, m0, s1, a3, 0.0) + axial
        for j in range(nm):
            r_q[j] -= (g * pc3) * p[j]
    # Schur complement (ArmBeamModel._joint_mass_s) and its adjugate solve (_solve_sym3).
    pr, hr = _projections(p, h, r_q, 0)
    pr /= mq
    hr /= mq
    k11, k12, k13, k22, k23, k33, inv_det = _schur_adjugate(c, mu, c2, c3, c23, a1, a2, a3,
                                                            b1, b2)
    q1 = r1 - (a1 * pr + hr)
    q2 = r2 - (a2 * pr + hr)
    q3 = r3 - (a3 * pr + hr)
    dd1, dd2, dd3 = _solve3(k11, k12, k13, k22, k23, k33, inv_det, q1, q2, q3)
    for i in range(nd):
        out[i] = x[nd + i]
    out[nd], out[nd + 1], out[nd + 2] = dd1, dd2, dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3
    sdd = dd1 + dd2 + dd3
    for j in range(nm):
        r_q[j] = (r_q[j] - ald * p[j] - sdd * h[j]) / mq


def _energy_scalar(x: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any,
                   beam_weight: bool) -> float:
    # ArmBeamModel.energy for paper kinematics: T = ½ẋᵀM(x)ẋ with M_θθ = M_links + m0 ββᵀ
    # + m0 α̃α̃ᵀ + S1(α̃1ᵀ + 1α̃ᵀ) + J 11ᵀ, M_θq = α̃pᵀ + 1hᵀ, M_qq = m_q I, written in the
    # scalars a = α̃·θ̇, b = β·θ̇, w = 1·θ̇; U = link gravity + ½Σ K_j q_j² (+ beam weight).
    l1, l2, l3, g, m0, s1, jj, mq = c[0], c[1], c[2], c[9], c[10], c[11], c[12], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    t1, t2, t3 = x[0], x[1], x[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    s1_, _, _, c2, s3, c3, s23, c23, s12, _, sphi, pc3 = _trig(t1, t2, t3)
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    l11, l12, l13, l22, l23, l33 = _link_mass(mu, c2, c3, c23)
    links = (l11 * d1 * d1 + l22 * d2 * d2 + l33 * d3 * d3
             + 2.0 * (l12 * d1 * d2 + l13 * d1 * d3 + l23 * d2 * d3))
    a = a1 * d1 + a2 * d2 + a3 * d3
    b = b1 * d1 + b2 * d2
    w = d1 + d2 + d3
    pdq = 0.0
    hdq = 0.0
    dqdq = 0.0
    strain = 0.0
    pq = 0.0
    for j in range(nm):
        qj, dqj = x[3 + j], x[nd + 3 + j]
        pdq += p[j] * dqj
        hdq += h[j] * dqj
        dqdq += dqj * dqj
        strain += k[j] * qj * qj
        pq += p[j] * qj
    kinetic = (0.5 * (links + m0 * (a * a + b * b) + jj * w * w + mq * dqdq) + s1 * a * w
               + a * pdq + w * hdq)
    potential = g * (mu1[0] * s1_ + mu1[1] * s12 + mu1[2] * sphi) + 0.5 * strain
    if beam_weight:
        p3y = l1 * s1_ + l2 * s12 + l3 * sphi
        potential += g * (m0 * p3y + s1 * sphi + pc3 * pq)
    result: float = kinetic + potential
    return result


def _root_loads_scalar(x: Any, tau: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any,
                       damping: Any, beam_weight: bool, acc: Any) -> tuple[float, float]:
    # ArmBeamModel.root_loads for paper kinematics, with θ̈, q̈ of ``_rhs`` (into acc):
    # EI u'''(0) = m0 α̃·θ̈ + S1 Σθ̈ + m0 α̃̇·θ̇ + p·q̈ [+ m0 g cos φ], and
    # −EI u''(0) = S1 α̃·θ̈ + J Σθ̈ + S1 α̃̇·θ̇ + h·q̈ [+ S1 g cos φ].
    _rhs(x, tau, c, mu, mu1, p, h, k, damping, beam_weight, acc)
    l1, l2, l3, g, m0, s1 = c[0], c[1], c[2], c[9], c[10], c[11]
    nm = p.shape[0]
    nd = 3 + nm
    t2, t3 = x[1], x[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    s3, c3 = np.sin(t3), np.cos(t3)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    a1, a2, a3, _, _ = _alpha(l1, l2, l3, s3, c3, s23, c23)
    ad1, ad2 = _alpha_dot(l1, l2, s3, s23, d2, d3)
    ald_v = ad1 * d1 + ad2 * d2
    shear, moment = _root(c, p, h, a1, a2, a3, acc[nd], acc[nd + 1], acc[nd + 2], ald_v, acc,
                          nd + 3)
    if beam_weight:
        cphi = np.cos(x[0] + t2 + t3)
        shear += m0 * g * cphi
        moment += s1 * g * cphi
    return -moment, shear


# The floating-frame and geometric-stiffening model (ArmBeamModel._extra_terms): the paper's
# terms above plus those of T ∋ c_bw(q) b w + ½ c_ww(q) w² + c_aw(q) a w + b g(q)ᵀq̇ in the
# scalars a = α̃·θ̇, b = β·θ̇, w = 1·θ̇ (model notes 5.1, docs/model.md §3), with
# c_bw = −p·q, c_ww = m_q q·q (floating frame), c_ww −= qᵀH1q, c_aw = −½ qᵀH0q, g = −H0q
# (stiffening). Separate functions: the paper model's kernel keeps its own code and numbers.

def _rhs_full_scalar(x: Any, tau: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any, k: Any,
                     damping: Any, beam_weight: bool, floating: bool, stiffening: bool,
                     h0: Any, h1: Any, scratch: Any, out: Any) -> None:
    # ArmBeamModel._rhs_terms, _extra_terms and accelerations (the g(q) path) at θ_c = θ,
    # θ̇_c = θ̇; h0, h1: H0 and H1 column-major (N² each); scratch: 3N floats (H0q, H1q,
    # H0q̇). ``out`` must not alias x: r_q is kept in its q̈ slots until the end.
    l1, l2, l3, g, m0, s1, jj, mq = c[0], c[1], c[2], c[9], c[10], c[11], c[12], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    t1, t2, t3 = x[0], x[1], x[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    _, pc1, s2, c2, s3, c3, s23, c23, _, pc2, sphi, pc3 = _trig(t1, t2, t3)
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    ad1, ad2 = _alpha_dot(l1, l2, s3, s23, d2, d3)
    ald_v = ad1 * d1 + ad2 * d2
    a = a1 * d1 + a2 * d2 + a3 * d3
    b = b1 * d1 + b2 * d2
    w = d1 + d2 + d3
    # β̇·θ̇ (ArmBeamModel._beta_dot).
    bd2 = l2 * c3 * d3
    bed_v = (l1 * c23 * (d2 + d3) + bd2) * d1 + bd2 * d2
    # H0q, H1q, H0q̇ by columns: the inner loop runs over independent sums, each in the
    # order of a row-by-row sum (the same numbers); at N = 16 the period took 70 µs against
    # 84 µs by rows (loaded machine). g = −H0q.
    h0q, h1q, h0dq = scratch[:nm], scratch[nm:2 * nm], scratch[2 * nm:3 * nm]
    for i in range(nm):
        h0q[i] = 0.0
        h1q[i] = 0.0
        h0dq[i] = 0.0
    if stiffening:
        for j in range(nm):
            qj, dqj = x[3 + j], x[nd + 3 + j]
            col = nm * j
            for i in range(nm):
                h0q[i] += h0[col + i] * qj
                h1q[i] += h1[col + i] * qj
                h0dq[i] += h0[col + i] * dqj
    # The modal right-hand side and the quadratic forms in one pass over the modes.
    r_q = out[nd + 3:]
    pdq = 0.0
    pq = 0.0
    qq = 0.0
    qdq = 0.0
    qh0q = 0.0
    qh1q = 0.0
    dqh1q = 0.0
    qh0dq = 0.0
    dqh0dq = 0.0
    gdq = 0.0
    for i in range(nm):
        qi, dqi = x[3 + i], x[nd + 3 + i]
        pdq += p[i] * dqi
        pq += p[i] * qi
        qq += qi * qi
        qdq += qi * dqi
        r_q[i] = -ald_v * p[i] - k[i] * qi
        r_q[i] -= damping[i] * dqi
        if beam_weight:
            r_q[i] -= (g * pc3) * p[i]
        bias = 0.0
        if floating:
            bias = (b * w) * p[i] - (w * w * mq) * qi
        if stiffening:
            qh0q += qi * h0q[i]
            qh1q += qi * h1q[i]
            dqh1q += dqi * h1q[i]
            qh0dq += qi * h0dq[i]
            dqh0dq += dqi * h0dq[i]
            gdq += -h0q[i] * dqi
            if beam_weight:
                r_q[i] += (g * sphi) * h0q[i]
            bias = -h0q[i] * bed_v + bias + (w * w) * h1q[i] + (a * w) * h0q[i]
        r_q[i] -= bias
    c11, c12, c13, c21, c22, c23_, c31, c32 = _coriolis(c, s2, s3, c3, s23, c23, d1, d2, d3)
    wv1, wv2, wv3 = _w_rate(l1, l2, s3, s23, d1, d2, d3)
    g1, g2, g3 = _gravity(g, mu1, pc1, pc2, pc3)
    rig_a, rig_1 = ald_v * m0, ald_v * s1
    r1 = _residual(tau[0], g1, c11, c12, c13, d1, d2, d3, pdq, wv1, rig_a, a1, rig_1)
    r2 = _residual(tau[1], g2, c21, c22, c23_, d1, d2, d3, pdq, wv2, rig_a, a2, rig_1)
    r3 = _residual(tau[2], g3, c31, c32, 0.0, d1, d2, d3, pdq, wv3, rig_a, a3, rig_1)
    if beam_weight:
        gc, gs = g * pc3, g * sphi * m0
        axial = g * sphi * pq
        r1 = r1 - _weight(gc, gs, m0, s1, a1, b1) + axial
        r2 = r2 - _weight(gc, gs, m0, s1, a2, b2) + axial
        r3 = r3 - _weight(gc, gs, m0, s1, a3, 0.0) + axial
    # Mass coefficients and their time derivatives (ċ_bw, ċ_ww, ċ_aw, ġ·q̇).
    c_bw = 0.0
    c_ww = 0.0
    c_aw = 0.0
    dc_bw = 0.0
    dc_ww = 0.0
    dc_aw = 0.0
    dg_dq = 0.0
    if floating:
        c_bw = -pq
        c_ww = mq * qq
        dc_bw = -pdq
        dc_ww = 2.0 * mq * qdq
    if stiffening:
        c_ww = c_ww - qh1q
        c_aw = -0.5 * qh0q
        dc_ww -= 2.0 * dqh1q
        dc_aw = -qh0dq
        dg_dq = -dqh0dq
        if beam_weight:
            hw = 0.5 * g * pc3 * qh0q
            r1, r2, r3 = r1 + hw, r2 + hw, r3 + hw
    # Velocity terms on the joints: α̃ ċ_aw w + β(ċ_bw w + ġ·q̇) + 1(…) + c_aw w Wθ̇
    # + (c_bw w + g·q̇)(β̇ − ∇θ(β·θ̇)).
    ca, cb = l1 * c23, l2 * c3
    wb1, wb2, wb3 = ca * (d2 + d3) + cb * d3, cb * d3 - ca * d1, -ca * d1 - cb * (d1 + d2)
    ones = c_aw * ald_v + dc_ww * w + dc_bw * b + c_bw * bed_v + dc_aw * a
    k_a, k_b, k_w, k_wb = dc_aw * w, dc_bw * w + dg_dq, c_aw * w, c_bw * w + gdq
    r1 = r1 - (a1 * k_a + b1 * k_b + ones + k_w * wv1 + k_wb * wb1)
    r2 = r2 - (a2 * k_a + b2 * k_b + ones + k_w * wv2 + k_wb * wb2)
    r3 = r3 - (a3 * k_a + ones + k_w * wv3 + k_wb * wb3)
    # Schur complement M_θθ − M_θq M_θqᵀ/m_q with M_θq = α̃pᵀ + 1hᵀ + βgᵀ
    # (ArmBeamModel._joint_mass_s with its c_b1, c_ab, c_bb terms; β3 = 0).
    pr, hr = _projections(p, h, r_q, 0)
    pg, hg = _projections(p, h, h0q, 0)
    pg, hg = -pg, -hg
    gr = 0.0
    gg = 0.0
    for i in range(nm):
        gr += -h0q[i] * r_q[i]
        gg += h0q[i] * h0q[i]
    pr, hr, gr = pr / mq, hr / mq, gr / mq
    c_aa, c_a1, c_11 = m0 - c[14], s1 + c_aw - c[15], jj + c_ww - c[16]
    c_b1, c_ab, cbb = c_bw - hg / mq, -pg / mq, m0 - gg / mq
    l11, l12, l13, l22, l23, l33 = _link_mass(mu, c2, c3, c23)
    e11 = l11 + cbb * b1 * b1 + c_aa * a1 * a1 + 2.0 * (c_a1 * a1 + c_b1 * b1
                                                       + c_ab * a1 * b1) + c_11
    e12 = (l12 + cbb * b1 * b2 + c_aa * a1 * a2 + c_a1 * (a1 + a2) + c_b1 * (b1 + b2)
           + c_ab * (a1 * b2 + b1 * a2) + c_11)
    e13 = l13 + c_aa * a1 * a3 + c_a1 * (a1 + a3) + c_b1 * b1 + c_ab * (b1 * a3) + c_11
    e22 = l22 + cbb * b2 * b2 + c_aa * a2 * a2 + 2.0 * (c_a1 * a2 + c_b1 * b2
                                                       + c_ab * a2 * b2) + c_11
    e23 = l23 + c_aa * a2 * a3 + c_a1 * (a2 + a3) + c_b1 * b2 + c_ab * (b2 * a3) + c_11
    e33 = l33 + c_aa * a3 * a3 + 2.0 * (c_a1 * a3) + c_11
    k11, k12, k13 = e22 * e33 - e23 * e23, e13 * e23 - e12 * e33, e12 * e23 - e13 * e22
    k22, k23, k33 = e11 * e33 - e13 * e13, e12 * e13 - e11 * e23, e11 * e22 - e12 * e12
    inv_det = 1.0 / (e11 * k11 + e12 * k12 + e13 * k13)
    q1 = r1 - (a1 * pr + hr + b1 * gr)
    q2 = r2 - (a2 * pr + hr + b2 * gr)
    q3 = r3 - (a3 * pr + hr)
    dd1, dd2, dd3 = _solve3(k11, k12, k13, k22, k23, k33, inv_det, q1, q2, q3)
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3
    sdd = dd1 + dd2 + dd3
    bdd = (b1 * dd1 + b2 * dd2) / mq
    for j in range(nm):
        r_q[j] = (r_q[j] - ald * p[j] - sdd * h[j]) / mq + bdd * h0q[j]
    for i in range(nd):
        out[i] = x[nd + i]
    out[nd], out[nd + 1], out[nd + 2] = dd1, dd2, dd3


def _energy_full_scalar(x: Any, c: Any, p: Any, beam_weight: bool, floating: bool,
                        stiffening: bool, h0: Any, h1: Any) -> float:
    # What the floating-frame and stiffening terms add to ArmBeamModel.energy (``_energy`` has
    # the rest): T ∋ c_bw b w + ½ c_ww w² + c_aw a w + b g·q̇, U ∋ −½ g sin φ qᵀH0q (weight
    # and stiffening).
    l1, l2, l3, g, mq = c[0], c[1], c[2], c[9], c[13]
    nm = p.shape[0]
    nd = 3 + nm
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    _, _, _, _, s3, c3, s23, c23, _, _, sphi, _ = _trig(x[0], x[1], x[2])
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    a = a1 * d1 + a2 * d2 + a3 * d3
    b = b1 * d1 + b2 * d2
    w = d1 + d2 + d3
    c_bw = 0.0
    c_ww = 0.0
    c_aw = 0.0
    gdq = 0.0
    qh0q = 0.0
    if floating:
        pq = 0.0
        qq = 0.0
        for i in range(nm):
            pq += p[i] * x[3 + i]
            qq += x[3 + i] * x[3 + i]
        c_bw = -pq
        c_ww = mq * qq
    if stiffening:
        qh1q = 0.0
        for i in range(nm):
            h0q = 0.0
            h1q = 0.0
            for j in range(nm):
                h0q += h0[i + nm * j] * x[3 + j]
                h1q += h1[i + nm * j] * x[3 + j]
            qh0q += x[3 + i] * h0q
            qh1q += x[3 + i] * h1q
            gdq -= h0q * x[nd + 3 + i]
        c_ww -= qh1q
        c_aw = -0.5 * qh0q
    result: float = c_bw * b * w + 0.5 * c_ww * w * w + c_aw * a * w + b * gdq
    if beam_weight and stiffening:
        result -= 0.5 * g * sphi * qh0q
    return result


def _root_loads_full_scalar(x: Any, tau: Any, c: Any, mu: Any, mu1: Any, p: Any, h: Any,
                            k: Any, damping: Any, beam_weight: bool, floating: bool,
                            stiffening: bool, h0: Any, h1: Any, scratch: Any,
                            acc: Any) -> tuple[float, float]:
    # ArmBeamModel.root_loads with the floating-frame and stiffening brackets, θ̈, q̈ of
    # ``_rhs_full`` (into acc): EI u'''(0) += m0 φ̇ A_e − φ̇² p·q [floating frame], −EI u''(0)
    # += S1 φ̇ A_e − φ̇² h·q [floating frame] + ∫N u' dr = φ̇² h·q / l − a_e p·q [stiffening],
    # a_e = β·θ̈ + β̇·θ̇ − φ̇ α̃·θ̇ [+ g sin φ].
    _rhs_full(x, tau, c, mu, mu1, p, h, k, damping, beam_weight, floating, stiffening, h0, h1,
              scratch, acc)
    l1, l2, l3, g, m0, s1, ell = c[0], c[1], c[2], c[9], c[10], c[11], c[8]
    nm = p.shape[0]
    nd = 3 + nm
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    dd1, dd2, dd3 = acc[nd], acc[nd + 1], acc[nd + 2]
    _, _, _, _, s3, c3, s23, c23, _, _, sphi, pc3 = _trig(x[0], x[1], x[2])
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    ad1, ad2 = _alpha_dot(l1, l2, s3, s23, d2, d3)
    ald_v = ad1 * d1 + ad2 * d2
    shear, moment = _root(c, p, h, a1, a2, a3, dd1, dd2, dd3, ald_v, acc, nd + 3)
    pq, hq = _projections(p, h, x, 3)
    w = d1 + d2 + d3
    if floating:
        b = b1 * d1 + b2 * d2
        shear += m0 * w * b - w * w * pq
        moment += s1 * w * b - w * w * hq
    if beam_weight:
        shear += m0 * g * pc3
        moment += s1 * g * pc3
    if stiffening:
        bd2 = l2 * c3 * d3
        bed_v = (l1 * c23 * (d2 + d3) + bd2) * d1 + bd2 * d2
        a_e = b1 * dd1 + b2 * dd2 + bed_v - w * (a1 * d1 + a2 * d2 + a3 * d3)
        if beam_weight:
            a_e += g * sphi
        moment += w * w * hq / ell - a_e * pq
    return -moment, shear


# Packed constants (one kernel argument): the scalars, μ (6), μ1 (3), the switches (1 beam
# weight + 2 floating frame + 4 stiffening: 0 or 1 for the paper model), then p, h, K and the
# modal damping, N each, and with floating frame or stiffening H0 and H1 (N² each,
# column-major).
_MU = len(_SCALARS)
_MU1, _WEIGHT, _MODES = _MU + 6, _MU + 9, _MU + 10
_FLOATING, _STIFFENING = 2, 4


def _unpack_consts(consts: Any) -> tuple[Any, ...]:
    # The model as one tuple: c, μ, μ1, p, h, K, damping, beam weight, floating frame,
    # stiffening, H0, H1 (H0 and H1 empty for the paper model).
    switches = int(consts[_WEIGHT])
    rest = consts.shape[0] - _MODES
    # 4N entries, or 4N + 2N² with H0 and H1: then (N + 1)² = 1 + rest/2.
    nm = rest // 4 if switches < _FLOATING else int(np.sqrt(1.0 + 0.5 * rest) + 0.5) - 1
    m = _MODES
    e = m + 4 * nm
    return (consts[:_MU], consts[_MU:_MU1], consts[_MU1:_WEIGHT], consts[m:m + nm],
            consts[m + nm:m + 2 * nm], consts[m + 2 * nm:m + 3 * nm],
            consts[m + 3 * nm:e], (switches & 1) != 0, (switches & _FLOATING) != 0,
            (switches & _STIFFENING) != 0, consts[e:e + nm * nm],
            consts[e + nm * nm:e + 2 * nm * nm])


def _finish_period(x: Any, tau: Any, th1: Any, th2: Any, th3: Any, info: Any) -> bool:
    # The blow-up bookkeeping of both periods after the sub-steps: info[0] = 1 if x is finite
    # (else 0), info[1] = the work of the held torque over the period, exact:
    # W = τ·(θ(t+dt) − θ(t)). Returns whether x is finite (the caller then sets info[2] = E).
    finite = True
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            finite = False
    info[1] = tau[0] * (x[0] - th1) + tau[1] * (x[1] - th2) + tau[2] * (x[2] - th3)
    info[0] = 1.0 if finite else 0.0
    return finite


def _advance_full_period(consts: Any, work: Any, x: Any, tau: Any, info: Any) -> None:
    # `_advance_period` for the floating-frame/stiffening model (the same bookkeeping, with
    # `_rhs_full` and E(x) with its extra terms). A function of its own, entered at the top of
    # `_advance_period`: the paper model's loop with a branch to this one in it ran 4-19 %
    # slower, with a per-call dispatcher of the two right-hand sides 1.7-2× slower.
    for i in range(3):
        if not np.isfinite(tau[i]):
            info[0] = -1.0
            return
    c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1 = _unpack(consts)
    h, substeps = work[0], int(work[1])
    size = x.shape[0]
    k1, k2, k3 = work[2:2 + size], work[2 + size:2 + 2 * size], work[2 + 2 * size:2 + 3 * size]
    k4, y = work[2 + 3 * size:2 + 4 * size], work[2 + 4 * size:2 + 5 * size]
    scratch = work[2 + 5 * size:]
    th1, th2, th3 = x[0], x[1], x[2]
    for _ in range(substeps):
        _rhs_full(x, tau, c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening,
                  h0, h1, scratch, k1)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k1[i]
        _rhs_full(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening,
                  h0, h1, scratch, k2)
        for i in range(size):
            y[i] = x[i] + (0.5 * h) * k2[i]
        _rhs_full(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening,
                  h0, h1, scratch, k3)
        for i in range(size):
            y[i] = x[i] + h * k3[i]
        _rhs_full(y, tau, c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening,
                  h0, h1, scratch, k4)
        for i in range(size):
            x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    if _finish(x, tau, th1, th2, th3, info):
        info[2] = (_energy(x, c, mu, mu1, p, hv, k, beam_weight)
                   + _energy_full(x, c, p, beam_weight, floating, stiffening, h0, h1))


def _advance_period(consts: Any, work: Any, x: Any, tau: Any, info: Any) -> None:
    # One period in place: n RK4 sub-steps (integrators.rk4_step: x + h/6 (k1 + 2(k2 + k3)
    # + k4)), then the blow-up bookkeeping of BlowupMonitor on the new state, so that the
    # plant needs a single compiled call per period. info = [status, τ·Δθ, E(x)]: status 1
    # finite, 0 not finite, −1 τ not finite (x untouched); E only for a finite state.
    if consts[_WEIGHT] >= _FLOATING:
        _advance_full(consts, work, x, tau, info)
        return
    for i in range(3):
        if not np.isfinite(tau[i]):
            info[0] = -1.0
            return
    c, mu, mu1, p, hv, k, damping, beam_weight, _, _, _, _ = _unpack(consts)
    # work = [h, n, k1, k2, k3, k4, y]: the sub-step set by PeriodKernel.set_substeps.
    h, substeps = work[0], int(work[1])
    size = x.shape[0]
    k1, k2, k3 = work[2:2 + size], work[2 + size:2 + 2 * size], work[2 + 2 * size:2 + 3 * size]
    k4, y = work[2 + 3 * size:2 + 4 * size], work[2 + 4 * size:2 + 5 * size]
    th1, th2, th3 = x[0], x[1], x[2]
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
    if _finish(x, tau, th1, th2, th3, info):
        info[2] = _energy(x, c, mu, mu1, p, hv, k, beam_weight)


def _energy_packed(consts: Any, x: Any) -> float:
    c, mu, mu1, p, hv, k, _, beam_weight, floating, stiffening, h0, h1 = _unpack(consts)
    result: float = _energy(x, c, mu, mu1, p, hv, k, beam_weight)
    if floating or stiffening:
        result += _energy_full(x, c, p, beam_weight, floating, stiffening, h0, h1)
    return result


def _root_loads_packed(consts: Any, work: Any, x: Any, tau: Any) -> tuple[float, float]:
    c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1 = _unpack(consts)
    acc = work[2:2 + x.shape[0]]
    if floating or stiffening:
        full: tuple[float, float] = _root_loads_full(x, tau, c, mu, mu1, p, hv, k, damping,
                                                     beam_weight, floating, stiffening, h0,
                                                     h1, work[2 + 5 * x.shape[0]:], acc)
        return full
    result: tuple[float, float] = _root_loads(x, tau, c, mu, mu1, p, hv, k, damping,
                                              beam_weight, acc)
    return result


def _rhs_packed(consts: Any, x: Any, tau: Any, scratch: Any, out: Any) -> None:
    c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0, h1 = _unpack(consts)
    if floating or stiffening:
        _rhs_full(x, tau, c, mu, mu1, p, hv, k, damping, beam_weight, floating, stiffening, h0,
                  h1, scratch, out)
    else:
        _rhs(x, tau, c, mu, mu1, p, hv, k, damping, beam_weight, out)


def available() -> bool:
    """Whether numba is importable and the kernel is not disabled (``FLEXBEAM_COMPILED=0``)."""
    if os.environ.get('FLEXBEAM_COMPILED', '1') == '0':
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


# The shared model terms, compiled inline into their callers: name in `model_terms`, function.
_TERMS = {'trig': _trig_scalar, 'alpha': _alpha_scalar, 'alpha_dot': _alpha_dot_scalar,
          'coriolis': _coriolis_scalar, 'w_rate': _w_rate_scalar, 'gravity': _gravity_scalar,
          'residual': _residual_scalar, 'weight': _weight_scalar,
          'link_mass': _link_mass_scalar, 'schur_adjugate': _schur_adjugate_scalar,
          'solve3': _solve3_scalar, 'projections': _projections_scalar,
          'root': _root_scalar}
_COMPILED_TERMS: dict[str, Any] = {}


def model_terms() -> dict[str, Any]:
    """
    Return the compiled shared model terms by name (the keys of ``_TERMS``); needs numba.

    ``inline='always'``: numba inlines them into each compiled caller (this module's kernel
    and `flexbeam_sim.model.compiled_observer`'s), which keeps its own error model and its
    numbers. numba's cache of a caller in another file does not see edits of these terms:
    after changing one, touch that file (or clear its ``__pycache__``) to recompile it.
    """
    if not _COMPILED_TERMS:
        from numba import njit

        # Bound to this module's names before any caller (or term calling a term) compiles.
        for name, function in _TERMS.items():
            _COMPILED_TERMS[name] = njit(inline='always', cache=True)(function)
            globals()[f'_{name}'] = _COMPILED_TERMS[name]
    return _COMPILED_TERMS


_COMPILED: dict[str, Any] = {}

# Explicit signatures: compiled (or loaded from the cache) once, and called through their
# entry points, which skip numba's per-call type dispatch (≈ 0.5 µs of a ≈ 6 µs period).
_F64 = 'float64[::1]'
_SIGNATURES = {
    'advance': f'void({_F64}, {_F64}, {_F64}, float64[:], {_F64})',
    'energy': f'float64({_F64}, {_F64})',
    'root_loads': f'UniTuple(float64, 2)({_F64}, {_F64}, {_F64}, {_F64})',
}


def _compiled() -> dict[str, Any]:
    if not _COMPILED:
        from numba import njit

        model_terms()
        # numpy's error model: a division by zero gives inf/NaN (reported as a blow-up by
        # the finiteness check) instead of a Python exception, and the divisions lose their
        # zero tests: the right-hand side is ≈ 25 % faster, bit for bit the same numbers.
        # The compiled callees are bound to these module names before their callers compile.
        global _rhs, _energy, _unpack, _root_loads, _rhs_full, _energy_full, _root_loads_full
        global _advance_full, _finish
        jit = njit(cache=True, error_model='numpy')
        _rhs = jit(_rhs_scalar)
        _energy = jit(_energy_scalar)
        _unpack = jit(_unpack_consts)
        _root_loads = jit(_root_loads_scalar)
        _rhs_full = jit(_rhs_full_scalar)
        _energy_full = jit(_energy_full_scalar)
        _root_loads_full = jit(_root_loads_full_scalar)
        _finish = jit(_finish_period)
        _advance_full = jit(_advance_full_period)
        _COMPILED['rhs'] = jit(_rhs_packed)
        for name, function in (('advance', _advance_period), ('energy', _energy_packed),
                               ('root_loads', _root_loads_packed)):
            dispatcher = njit(_SIGNATURES[name], cache=True, error_model='numpy')(function)
            overload = dispatcher.overloads[dispatcher.signatures[0]]
            _COMPILED[name] = getattr(overload, 'entry_point', dispatcher)
    return _COMPILED


# The names the compiled callers call; the compiled functions once `_compiled` has run.
_rhs = _rhs_scalar
_energy = _energy_scalar
_unpack = _unpack_consts
_root_loads = _root_loads_scalar
_rhs_full = _rhs_full_scalar
_energy_full = _energy_full_scalar
_root_loads_full = _root_loads_full_scalar
_finish = _finish_period
_advance_full = _advance_full_period
_trig = _trig_scalar
_alpha = _alpha_scalar
_alpha_dot = _alpha_dot_scalar
_coriolis = _coriolis_scalar
_w_rate = _w_rate_scalar
_gravity = _gravity_scalar
_residual = _residual_scalar
_weight = _weight_scalar
_link_mass = _link_mass_scalar
_schur_adjugate = _schur_adjugate_scalar
_solve3 = _solve3_scalar
_projections = _projections_scalar
_root = _root_scalar


def packed_constants(model: ArmBeamModel) -> FloatArray:
    """
    Return the model's constants in one array, the layout the packed kernels unpack.

    Parameters
    ----------
    model : ArmBeamModel
        The model.

    Returns
    -------
    numpy.ndarray
        The 18 scalars (L1 … ρK, l, g, m0, S1, J, m_q, Schur constants), μ (6), μ1 (3), the
        switches (1 beam weight + 2 floating frame + 4 geometric stiffening; 0 or 1 for the
        paper kinematics), then p [kg], h [kg m], K [N/m] and the modal damping [kg/s], N
        each, and with the floating-frame or stiffening terms on H0 [kg/m] and H1 [kg], N²
        each, column-major (read by columns in `_rhs_full_scalar`).
    """
    params = model.params
    c = np.array([float(getattr(model, name)) for name in _SCALARS])
    damping = (np.asarray(model.damping, dtype=float) if params.damping_ratio > 0.0
               else np.zeros(model.n_modes))
    switches = ((1 if params.beam_weight else 0) + (_FLOATING if params.floating_frame else 0)
                + (_STIFFENING if params.geometric_stiffening else 0))
    parts = [c, np.array(model._mu_s, dtype=float), np.array(model._mu1_s, dtype=float),
             np.array([float(switches)]), np.asarray(model.p, dtype=float),
             np.asarray(model.h, dtype=float), np.asarray(model.K, dtype=float), damping]
    if switches >= _FLOATING:
        parts += [np.asarray(model.H0, dtype=float).ravel(order='F'),
                  np.asarray(model.H1, dtype=float).ravel(order='F')]
    return np.ascontiguousarray(np.concatenate(parts))


def rhs_function(model: ArmBeamModel) -> Callable[[FloatArray, FloatArray], FloatArray] | None:
    """Compiled ẋ = f(x, τ) of the model (as ``model.rhs``), or None when not available."""
    if not available():
        return None
    rhs = _compiled()['rhs']
    consts = packed_constants(model)

    def f(x: FloatArray, tau: FloatArray) -> FloatArray:
        out = np.empty(x.shape[0])
        rhs(consts, np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(tau, dtype=float),
            np.empty(3 * model.n_modes), out)
        return out

    return f


class PeriodKernel:
    """
    The compiled plant computations of one model: RK4 period, energy, root loads.

    Parameters
    ----------
    model : ArmBeamModel
        The plant model: any switches (paper kinematics or floating frame and/or stiffening,
        beam weight, modal damping).

    Attributes
    ----------
    advance : callable
        ``advance(x, τ, info)``: n RK4 sub-steps of h [s] (`set_substeps`) with τ [N m] held,
        x updated in place, then ``info[:] = [status, τ·Δθ [J], E(x) [J]]`` (status 1: x
        finite; 0: not finite; −1: τ not finite, x untouched; E only when status is 1). x and
        info (3,) must be C-contiguous float64 arrays, τ a float64 array of shape (3,): the
        compiled entry point does not check (`Plant.step` guarantees it). A C-level partial
        of the entry point: no Python frame per period.
    """

    def __init__(self, model: ArmBeamModel) -> None:
        compiled = _compiled()
        self.consts = packed_constants(model)
        # [h, n, k1, k2, k3, k4, y, scratch]: the sub-step, the RK4 stages and the full
        # model's H0q, H1q, H0q̇ (3N), reused every period.
        self._work = np.zeros(2 + 5 * model.n_state + 3 * model.n_modes)
        self.advance: Callable[[FloatArray, FloatArray, FloatArray], None] = (
            functools.partial(compiled['advance'], self.consts, self._work))
        self._energy = functools.partial(compiled['energy'], self.consts)
        self._root_loads = functools.partial(compiled['root_loads'], self.consts, self._work)

    def set_substeps(self, h: float, substeps: int) -> None:
        """Set the RK4 sub-step h [s] and the number n of sub-steps of `advance`."""
        self._work[0], self._work[1] = float(h), float(int(substeps))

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

        The same as ``ArmBeamModel.root_loads(x, *accelerations(x, τ))`` (eq. 11's
        accelerations; notes 4.1, 5.3).
        """
        moment, shear = self._root_loads(np.ascontiguousarray(x, dtype=np.float64),
                                         np.ascontiguousarray(tau, dtype=np.float64))
        return float(moment), float(shear)


def period_kernel(model: ArmBeamModel) -> PeriodKernel | None:
    """
    Return the compiled computations of the model, or None when not available.

    Parameters
    ----------
    model : ArmBeamModel
        The plant model: any switches of ``ModelParams``. With the floating-frame and/or
        stiffening terms the period runs `_advance_full_period`: 1.2× the paper model's
        period at N = 4, 1.7-1.8× at N = 8, 1.4-2.5× at N = 16 (``benchmarks/plant.py``),
        120-190× faster than the numpy path.

    Returns
    -------
    PeriodKernel or None
        Callable as ``step(x, τ, h, n) -> x(t + n h)``; None without numba or with
        ``FLEXBEAM_COMPILED=0``. Compiles (or loads the cache) here, not inside the first
        real-time period.
    """
    if not available():
        return None
    return PeriodKernel(model)

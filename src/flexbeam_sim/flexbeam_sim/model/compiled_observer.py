r"""Optional compiled (numba) kernel of one observer update (eqs. 23-25), paper kinematics only.

`flexbeam_observer.observer.Observer` integrates the observer over one sample interval with
the exponential step x̂ ← x̂ + h φ1(hJ) g(x̂) of the frozen affine system (coefficients at the
measured θ_c, θ̇_c, torque held) and then evaluates the estimate's accelerations, root loads
and F̂ at the new sample. Its numpy path builds J = ∂g/∂x̂ from
``ArmBeamModel.generalized_forces`` and ``force_jacobian`` and exponentiates the
(2(3+N)+1)-square augmented matrix with ``scipy.linalg.expm``; this module evaluates the same
model terms in compiled scalar code and the same exponential to round-off:

* the frozen right-hand side r and its coefficients (the terms of
  ``ArmBeamModel._rhs_terms`` / ``force_jacobian`` with θ_c ≠ θ̂: C(θ_c, θ̇_c), W(θ_c)θ̇_c,
  α̃̇(θ_c, θ̇_c), G(θ_c), the beam weight and modal damping when switched on), and M_full⁻¹
  applied by the 3×3 Schur complement of M_qq = m_q I (as ``accelerations``); the scalar
  model terms are the plant kernel's (`flexbeam_sim.model.compiled.model_terms`, inlined);
* exp(B) e with B = [[hJ, hg], [0, 0]] by its truncated Taylor series on s sub-intervals
  (Al-Mohy & Higham's action of the matrix exponential [2]) after an exact power-of-two
  diagonal balancing of B (Parlett-Reinsch, once per observer at θd, plus a power of two on
  the hg column when it dominates). Unlike scipy's Padé approximant it needs only
  matrix-vector products: dense up to ``_DENSE_MODES`` modes over the rows of B that are
  not trivial (the 3+N dynamic rows, in LLVM vectors of four rows, ``_intrinsics``; the
  kinematic rows d/dt (θ̂, q̂) = (θ̂̇, q̂̇) are two entries each; the injected variant's L H
  fills every row), O(N) above (the 2N mode columns of J are M_full⁻¹ of diagonal and
  rank-one force columns: three lifted columns L S⁻¹ e_i and four projections,
  ``_modal_product``). The truncation is at the unit round-off (2⁻⁵³), so the step is the
  same exact solution of the frozen problem, not another integrator (degree ≤ 40, see
  ``_THETA``).
* the estimate: accelerations at the new sample (θ_c, θ̇_c of that sample, torque held over
  the interval) and the force-summation root loads EI û''(0), EI û'''(0) and F̂ (A16-A18) as
  ``ArmBeamModel.root_loads`` and ``F``.

Entry points for compiled callers: ``_update(pack, lgain, scale, sample, x, out)`` (one update,
its own scratch) and ``_update_into(…, out, work)`` with a caller's work array of
``_work_size(N)`` values (any contents; no allocation), the same numbers bit for bit as
``ObserverKernel`` (whose batch runs ``_update_into`` with one work array).

``FLEXBEAM_COMPILED=0`` disables it (`flexbeam_sim.model.compiled.available`); without numba,
or with the floating-frame / stiffening terms, the observer runs its numpy path. Checked
against the numpy path in ``tests/observer/test_compiled_observer.py``.

References
----------
.. [1] Dynamic modeling and infinite-dimensional observer-based control for manipulation of
   flexible beam by a multi-link robot, Complex & Intelligent Systems 9:3249-3260 (2023).
.. [2] A. H. Al-Mohy and N. J. Higham, Computing the action of the matrix exponential, with an
   application to exponential integrators, SIAM J. Sci. Comput. 33(2):488-511 (2011).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_sim.model.compiled import _SCALARS, available, model_terms
from flexbeam_sim.model.compiled import _alpha_dot_scalar as _alpha_dot
from flexbeam_sim.model.compiled import _alpha_scalar as _alpha
from flexbeam_sim.model.compiled import _coriolis_scalar as _coriolis
from flexbeam_sim.model.compiled import _gravity_scalar as _gravity
from flexbeam_sim.model.compiled import _projections_scalar as _projections
from flexbeam_sim.model.compiled import _residual_scalar as _residual
from flexbeam_sim.model.compiled import _root_scalar as _root
from flexbeam_sim.model.compiled import _schur_adjugate_scalar as _schur_adjugate
from flexbeam_sim.model.compiled import _solve3_scalar as _solve3
from flexbeam_sim.model.compiled import _trig_scalar as _trig
from flexbeam_sim.model.compiled import _w_rate_scalar as _w_rate
from flexbeam_sim.model.compiled import _weight_scalar as _weight

if TYPE_CHECKING:
    from flexbeam_sim.model.arm_beam import ArmBeamModel

FloatArray = NDArray[np.float64]

# θ_m of Al-Mohy & Higham [2] (Table A.3 for m ≤ 30, Table 3.1 for 35 and 40; the values of
# scipy.sparse.linalg's expm_multiply) at tolerance
# 2⁻⁵³: ‖B/s‖₁ ≤ θ_m bounds the backward error of the degree-m Taylor polynomial by the unit
# round-off. Degrees above 40 are not used: a term of the series may reach
# max_k θ^k/k! ≈ e^θ/√(2πθ) (66 at θ_40 = 6) times the result, and its rounding with it.
_DEGREES = np.array([*range(1, 31), 35, 40], dtype=float)
_THETA = np.array([
    2.29e-16, 2.58e-8, 1.39e-5, 3.40e-4, 2.40e-3, 9.07e-3, 2.38e-2, 5.00e-2, 8.96e-2, 1.44e-1,
    2.14e-1, 3.00e-1, 4.00e-1, 5.14e-1, 6.41e-1, 7.81e-1, 9.31e-1, 1.09, 1.26, 1.44,
    1.62, 1.82, 2.01, 2.22, 2.43, 2.64, 2.86, 3.08, 3.31, 3.54, 4.7, 6.0])
_TOLERANCE = 2.0**-53
# Up to this many modes the exponential's products use the dense rows of the balanced matrix
# (vectorised), above it ``_modal_product`` (six dense joint columns and three lifted ones,
# O(N)): 5.0 against 6.0 µs per update at N = 8, 19 against 21 µs at N = 16, 88 against
# 137 µs at N = 32 (paper variant, session 3). With session 4's vector intrinsics dense is
# 11.7 against 12.7 µs at N = 16 but 95 against 62 µs at N = 32; kept at 12, since the two
# products round differently (states 1.7e-12 of their scale apart over bags/paper at N = 16).
_DENSE_MODES = 12

# Layout of the packed constants vector: the plant kernel's model scalars (its layout, which
# the shared model terms index), then EI, s, the beam-weight and injected switches, μ (6),
# μ1 (3), kp, kd, and p, h, K, D (N each), then the degrees m and their θ_m (32 each).
_HEAD = len(_SCALARS) + 4 + 6 + 3 + 3 + 3


def _pack(model: ArmBeamModel, sign: float, kp: FloatArray, kd: FloatArray,
          injected: bool) -> FloatArray:
    damping = (np.asarray(model.damping, dtype=float) if model.params.damping_ratio > 0.0
               else np.zeros(model.n_modes))
    return np.concatenate((
        [float(getattr(model, name)) for name in _SCALARS],
        [model.EI, sign, float(bool(model.params.beam_weight)), float(injected)],
        model._mu_s, model._mu1_s, kp, kd, model.p, model.h, model.K, damping, _DEGREES, _THETA,
    )).astype(float)


def _frozen_terms(pack: Any, nm: int, x: Any, tc: Any, dc: Any, tau: Any, work: Any) -> None:
    # Coefficients of the observer's frozen system at θ_c = tc, θ̇_c = dc and its right-hand
    # side r at x̂ (ArmBeamModel._rhs_terms with joint_force = s(kd(θ̂̇ − θ̇_c) + kp(θ̂ − θ_c))).
    # work[0:64]: scalars (see the index comments), work[64 + j]: r_q.
    l1, l2, l3, g, m0, s1 = pack[0], pack[1], pack[2], pack[9], pack[10], pack[11]
    sign, beam_weight = pack[19], pack[20] > 0.5
    mu1 = pack[28:31]
    kp, kd = pack[31:34], pack[34:37]
    p = pack[_HEAD:_HEAD + nm]
    k = pack[_HEAD + 2 * nm:_HEAD + 3 * nm]
    damping = pack[_HEAD + 3 * nm:_HEAD + 4 * nm]
    nd = 3 + nm
    # Six calls and the addition theorems (the plant kernel's set-up).
    _, pc1, s2, c2, s3, c3, s23, c23, _, pc2, sphi, pc3 = _trig(tc[0], tc[1], tc[2])
    e1, e2, e3 = dc[0], dc[1], dc[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    # α̃(θ_c), β(θ_c), α̃̇(θ_c, θ̇_c), C(θ_c, θ̇_c), W(θ_c) θ̇_c, G(θ_c): `flexbeam_sim.model.compiled`.
    a1, a2, a3, b1, b2 = _alpha(l1, l2, l3, s3, c3, s23, c23)
    ad1, ad2 = _alpha_dot(l1, l2, s3, s23, e2, e3)
    c11, c12, c13, c21, c22, c23_, c31, c32 = _coriolis(pack, s2, s3, c3, s23, c23, e1, e2, e3)
    wv1, wv2, wv3 = _w_rate(l1, l2, s3, s23, e1, e2, e3)
    g1, g2, g3 = _gravity(g, mu1, pc1, pc2, pc3)
    ald_v = ad1 * d1 + ad2 * d2
    pdq = 0.0
    pq = 0.0
    for j in range(nm):
        pdq += p[j] * x[nd + 3 + j]
        pq += p[j] * x[3 + j]
    rig_a, rig_1 = ald_v * m0, ald_v * s1
    r1 = _residual(tau[0], g1, c11, c12, c13, d1, d2, d3, pdq, wv1, rig_a, a1, rig_1)
    r2 = _residual(tau[1], g2, c21, c22, c23_, d1, d2, d3, pdq, wv2, rig_a, a2, rig_1)
    r3 = _residual(tau[2], g3, c31, c32, 0.0, d1, d2, d3, pdq, wv3, rig_a, a3, rig_1)
    for j in range(nm):
        work[64 + j] = -ald_v * p[j] - k[j] * x[3 + j] - damping[j] * x[nd + 3 + j]
    axial_coef = 0.0
    if beam_weight:
        gc, gs = g * pc3, g * sphi * m0
        axial_coef = g * sphi
        axial = axial_coef * pq
        r1 = r1 - _weight(gc, gs, m0, s1, a1, b1) + axial
        r2 = r2 - _weight(gc, gs, m0, s1, a2, b2) + axial
        r3 = r3 - _weight(gc, gs, m0, s1, a3, 0.0) + axial
        for j in range(nm):
            work[64 + j] -= (g * pc3) * p[j]
    # Injection of eq. 23 with the corrected (or printed) sign, on the joint rows.
    r1 -= sign * (kd[0] * (d1 - e1) + kp[0] * (x[0] - tc[0]))
    r2 -= sign * (kd[1] * (d2 - e2) + kp[1] * (x[1] - tc[1]))
    r3 -= sign * (kd[2] * (d3 - e3) + kp[2] * (x[2] - tc[2]))
    # Scalars for the Jacobian columns and the Schur solve.
    work[0], work[1], work[2] = a1, a2, a3
    work[3], work[4] = b1, b2
    work[5], work[6] = ad1, ad2
    work[7], work[8], work[9] = c11, c12, c13
    work[10], work[11], work[12] = c21, c22, c23_
    work[13], work[14] = c31, c32
    work[15], work[16], work[17] = wv1, wv2, wv3
    work[18], work[19], work[20] = r1, r2, r3
    work[21] = axial_coef
    work[22], work[23], work[24] = c2, c3, c23
    work[25] = pc3
    work[26], work[27] = s3, s23
    _schur_inverse(pack, work)


def _schur_inverse(pack: Any, work: Any) -> None:
    # Adjugate of the 3×3 Schur complement M_θθ − M_θq M_θqᵀ/m_q (ArmBeamModel._joint_mass_s
    # with m0 − p·p/m_q, S1 − p·h/m_q, J − h·h/m_q) into work[30:37]: k11 k12 k13 k22 k23 k33,
    # 1/det.
    k11, k12, k13, k22, k23, k33, inv_det = _schur_adjugate(
        pack, pack[22:28], work[22], work[23], work[24], work[0], work[1], work[2], work[3],
        work[4])
    work[30], work[31], work[32] = k11, k12, k13
    work[33], work[34], work[35] = k22, k23, k33
    work[36] = inv_det


def _mass_solve(pack: Any, nm: int, work: Any, f1: float, f2: float, f3: float, fq: Any,
                out: Any, offset: int) -> None:
    # M_full⁻¹ (f_θ, f_q) by the Schur complement (ArmBeamModel.accelerations): writes θ̈ to
    # out[offset + i], q̈ to out[offset + 3 + j].
    mq = pack[13]
    p = pack[_HEAD:_HEAD + nm]
    hv = pack[_HEAD + nm:_HEAD + 2 * nm]
    a1, a2, a3 = work[0], work[1], work[2]
    pr, hr = _projections(p, hv, fq, 0)
    pr /= mq
    hr /= mq
    q1 = f1 - (a1 * pr + hr)
    q2 = f2 - (a2 * pr + hr)
    q3 = f3 - (a3 * pr + hr)
    k11, k12, k13, k22, k23, k33, inv_det = (work[30], work[31], work[32], work[33], work[34],
                                             work[35], work[36])
    dd1, dd2, dd3 = _solve3(k11, k12, k13, k22, k23, k33, inv_det, q1, q2, q3)
    out[offset] = dd1
    out[offset + 1] = dd2
    out[offset + 2] = dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3
    sdd = dd1 + dd2 + dd3
    ddq = out[offset + 3:offset + 3 + nm]
    for j in range(nm):
        ddq[j] = (fq[j] - ald * p[j] - sdd * hv[j]) / mq


def _layout(nm: int, injected: bool) -> tuple[int, int]:
    # Rows of B held dense, r0 … 2(3+N) − 1, and their column stride (padded to a multiple of
    # four: whole vectors in ``_dense_rows``). Paper: the 3+N dynamic rows (the kinematic rows
    # d/dt (θ̂, q̂) = (θ̂̇, q̂̇) have two entries each, kept in ``kin``); injected: every row
    # (L H fills the kinematic rows too).
    nd = 3 + nm
    r0 = 0 if injected else nd
    return r0, 4 * ((2 * nd - r0 + 3) // 4)


def _work_size(nm: int) -> int:
    # Length of the work array of ``_update_into`` (the largest layout: injected).
    nd = 3 + nm
    width = 2 * nd + 1
    _, stride = _layout(nm, True)
    return 64 + 3 * nm + 6 + stride * width + 4 * nd + width + 2 * (stride + width) + (
        10 * stride + 9 * nm + 7)


def _column(pack: Any, nm: int, work: Any, f1: float, f2: float, f3: float, pr: float,
            hr: float, extra: float, block: Any, base: int) -> None:
    # One column of M_full⁻¹ f by the Schur complement (``_mass_solve``) for the columns of B
    # whose mode part is f_q = c e_j or −p α̃̇_j: the caller gives pr = p·f_q/m_q,
    # hr = h·f_q/m_q and extra (q̈ = −((α̃·θ̈ + extra) p + (Σθ̈) h)/m_q) and adds c/m_q on
    # row j. Writes θ̈ to block[base + i], q̈ to block[base + 3 + j].
    mq = pack[13]
    p = pack[_HEAD:_HEAD + nm]
    hv = pack[_HEAD + nm:_HEAD + 2 * nm]
    a1, a2, a3 = work[0], work[1], work[2]
    dd1, dd2, dd3 = _solve3(work[30], work[31], work[32], work[33], work[34], work[35],
                            work[36], f1 - (a1 * pr + hr), f2 - (a2 * pr + hr),
                            f3 - (a3 * pr + hr))
    block[base] = dd1
    block[base + 1] = dd2
    block[base + 2] = dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3 + extra
    sdd = dd1 + dd2 + dd3
    ddq = block[base + 3:base + 3 + nm]
    inv_mq = 1.0 / mq
    for j in range(nm):
        ddq[j] = -(ald * p[j] + sdd * hv[j]) * inv_mq


def _augmented(pack: Any, lgain: Any, nm: int, x: Any, dt: float, tc: Any, dc: Any, tau: Any,
               scale: Any, work: Any, fq: Any, block: Any, kin: Any,
               rinv: Any) -> tuple[float, float]:
    # T⁻¹ B T of B = [[h J, h g(x̂)], [0, 0]] (Observer._jacobian, paper kinematics),
    # T = diag(scale, 1): rows r0 … 2(3+N) − 1 (``_layout``) column-major in block
    # (block[c stride + i] = row r0 + i, column c; the padding rows zero) and, for r0 = 3+N,
    # the kinematic rows' entries in kin (kin[i] at column 3+N+i, kin[3+N+i] at the last).
    nd = 3 + nm
    size = 2 * nd
    width = size + 1
    injected = pack[21] > 0.5
    r0, stride = _layout(nm, injected)
    sign = pack[19]
    kp, kd = pack[31:34], pack[34:37]
    p = pack[_HEAD:_HEAD + nm]
    hv = pack[_HEAD + nm:_HEAD + 2 * nm]
    k = pack[_HEAD + 2 * nm:_HEAD + 3 * nm]
    damping = pack[_HEAD + 3 * nm:_HEAD + 4 * nm]
    # p·p/m_q, p·h/m_q: the model's constants.
    m0, s1, mq, pp, ph = pack[10], pack[11], pack[13], pack[14], pack[15]
    _frozen_terms(pack, nm, x, tc, dc, tau, work)
    a1, a2, a3 = work[0], work[1], work[2]
    ad1, ad2 = work[5], work[6]
    axial_coef = work[21]
    for i in range(stride * width):
        block[i] = 0.0
    # Kinematic rows: d/dt (θ̂, q̂) = (θ̂̇, q̂̇) (unscaled here, as the dynamic rows).
    if r0 == 0:
        for i in range(nd):
            block[(nd + i) * stride + i] = 1.0
            block[size * stride + i] = x[nd + i]
    # Dynamic rows (offset o in a column): columns of M_full⁻¹ ∂r/∂x̂ (force_jacobian plus
    # the injection).
    o = nd - r0
    for j in range(3):
        # θ̂_j: −s kp_j on joint row j.
        f = -sign * kp[j]
        _column(pack, nm, work, f if j == 0 else 0.0, f if j == 1 else 0.0,
                f if j == 2 else 0.0, 0.0, 0.0, 0.0, block, j * stride + o)
    for j in range(nm):
        # q̂_j: −K_j on mode row j, the weight's axial part g sin φ p_j on every joint row.
        f = axial_coef * p[j]
        base = (3 + j) * stride + o
        _column(pack, nm, work, f, f, f, -k[j] * p[j] / mq, -k[j] * hv[j] / mq, 0.0, block,
                base)
        block[base + 3 + j] -= k[j] / mq
    ald = (ad1, ad2, 0.0)
    crow = ((work[7], work[8], work[9]), (work[10], work[11], work[12]),
            (work[13], work[14], 0.0))
    lever = (m0 * a1 + s1, m0 * a2 + s1, m0 * a3 + s1)
    for j in range(3):
        # θ̂̇_j: −C_ij − (m0 α̃_i + S1) α̃̇_j − s kd_i δ_ij; modes −p α̃̇_j.
        f1 = -crow[0][j] - lever[0] * ald[j] - (sign * kd[0] if j == 0 else 0.0)
        f2 = -crow[1][j] - lever[1] * ald[j] - (sign * kd[1] if j == 1 else 0.0)
        f3 = -crow[2][j] - lever[2] * ald[j] - (sign * kd[2] if j == 2 else 0.0)
        _column(pack, nm, work, f1, f2, f3, -pp * ald[j], -ph * ald[j], ald[j],
                block, (nd + j) * stride + o)
    for j in range(nm):
        # q̂̇_j: −(W θ̇_c) p_j on the joints, −D_j on mode row j.
        base = (nd + 3 + j) * stride + o
        _column(pack, nm, work, -work[15] * p[j], -work[16] * p[j], -work[17] * p[j],
                -damping[j] * p[j] / mq, -damping[j] * hv[j] / mq, 0.0, block, base)
        block[base + 3 + j] -= damping[j] / mq
    # g's dynamic part M_full⁻¹ r(x̂).
    for i in range(nm):
        fq[i] = work[64 + i]
    _mass_solve(pack, nm, work, work[18], work[19], work[20], fq, block, size * stride + o)
    if injected:
        # Injected variant: J −= L H, g += L (y − H x̂), y = (θ_c, θ̇_c), H picks θ̂, θ̂̇.
        for i in range(size):
            lo = 6 * i
            acc = 0.0
            for j in range(3):
                block[j * stride + i] -= lgain[lo + j]
                block[(nd + j) * stride + i] -= lgain[lo + 3 + j]
                acc += lgain[lo + j] * (tc[j] - x[j]) + lgain[lo + 3 + j] * (dc[j] - x[nd + j])
            block[size * stride + i] += acc
    # h and the balancing h T_c / T_i (powers of two: the reciprocals and products exact),
    # and the 1-norms of T⁻¹ B T's columns on the way (the kinematic entry of column 3+N+i is
    # kin[i]): ‖·‖₁ over the columns of J and the last column's (see ``_exp_action``).
    for i in range(size):
        rinv[i] = 1.0 / scale[i]
    if r0 > 0:
        for i in range(nd):
            kin[i] = dt * (scale[nd + i] * rinv[i])
            kin[nd + i] = dt * x[nd + i] * rinv[i]
    columns = block[:width * stride].reshape((width, stride))
    row_inv = rinv[r0:size]
    norm = 0.0
    col = 0.0
    for c in range(width):
        factor = dt * (scale[c] if c < size else 1.0)
        entries = columns[c]
        col = 0.0
        for i in range(size - r0):
            value = entries[i] * (factor * row_inv[i])
            entries[i] = value
            col += abs(value)
        if c < size:
            if r0 > 0 and c >= nd:
                col += kin[c - nd]
            norm = max(norm, col)
    if r0 > 0:
        for i in range(nd):
            col += abs(kin[nd + i])
    return norm, col


def _balance(bmat: Any, width: int, scale: Any) -> None:
    # Parlett-Reinsch balancing with powers of two of a row-major B (scale = diag D with
    # D⁻¹ B D balanced; B is left scaled). The last row of B is zero, so the last coordinate
    # is never scaled (scale = 1 there).
    for i in range(width):
        scale[i] = 1.0
    for _ in range(30):
        converged = True
        for i in range(width):
            c = 0.0
            r = 0.0
            for j in range(width):
                if j != i:
                    c += abs(bmat[j * width + i])
                    r += abs(bmat[i * width + j])
            if c == 0.0 or r == 0.0:
                continue
            total = c + r
            f = 1.0
            g = r / 2.0
            while c < g:
                f *= 2.0
                c *= 4.0
            g = r * 2.0
            while c > g:
                f /= 2.0
                c /= 4.0
            if (c + r) / f < 0.95 * total:
                converged = False
                scale[i] *= f
                for j in range(width):
                    bmat[i * width + j] /= f
                    bmat[j * width + i] *= f
        if converged:
            break


def _scaling(pack: Any, lgain: Any, x: Any, tc: Any, scale: Any) -> None:
    # The observer's fixed balancing D: Parlett-Reinsch on B at x̂, θ_c = tc, arm at rest.
    # Balancing is invariant to the step h, and the structure of J (stiffness, mass, gains)
    # hardly changes with the pose, so one D serves every step; it only sets the cost (the
    # number of products), the result is exp(B) e to the round-off whatever D is.
    size = x.shape[0]
    nd = size // 2
    nm = nd - 3
    width = size + 1
    r0, stride = _layout(nm, pack[21] > 0.5)
    zero = np.zeros(3)
    for i in range(width):
        scale[i] = 1.0
    block = np.empty(stride * width)
    kin = np.empty(size)
    _augmented(pack, lgain, nm, x, 1e-3, tc, zero, zero, scale, np.empty(64 + nm),
               np.empty(nm), block, kin, np.empty(size))
    # The row-major B of ``_balance``.
    bmat = np.zeros(width * width)
    for c in range(width):
        for i in range(size - r0):
            bmat[(r0 + i) * width + c] = block[c * stride + i]
    if r0 > 0:
        for i in range(nd):
            bmat[i * width + nd + i] = kin[i]
            bmat[i * width + size] = kin[nd + i]
    _balance(bmat, width, scale)


def _dense_rows(block: Any, stride: int, count: int, v: Any, voff: int, factor: float,
                rows: Any, roff: int) -> None:
    # rows[roff + i] = Σ_c block[c stride + i] (v[voff + c] factor) over the first ``count``
    # columns of the column-major block, for i < stride (a multiple of four): four columns
    # at a time, ((b0 v0 + b1 v1) + (b2 v2 + b3 v3)) added to the sum in column order, then
    # a pair and a single column for the rest. The reference of the compiled intrinsic
    # (``_intrinsics``), which gives the same numbers bit for bit.
    top = count - count % 4
    for i in range(stride):
        acc = 0.0
        for c in range(0, top, 4):
            acc += ((block[c * stride + i] * (v[voff + c] * factor)
                     + block[(c + 1) * stride + i] * (v[voff + c + 1] * factor))
                    + (block[(c + 2) * stride + i] * (v[voff + c + 2] * factor)
                       + block[(c + 3) * stride + i] * (v[voff + c + 3] * factor)))
        c = top
        if count - c >= 2:
            acc += (block[c * stride + i] * (v[voff + c] * factor)
                    + block[(c + 1) * stride + i] * (v[voff + c + 1] * factor))
            c += 2
        if c < count:
            acc += block[c * stride + i] * (v[voff + c] * factor)
        rows[roff + i] = acc


def _accumulate(y: Any, t: Any, toff: int, n: int) -> float:
    # y[:n] += t[toff:toff + n] and the largest |t_i| (the next term's norm ‖·‖∞ for AMH's
    # test; a NaN is passed over, as max(c, |t_i|) does). The reference of the compiled
    # intrinsic (``_intrinsics``, vectors of four): the same numbers.
    peak = 0.0
    for i in range(n):
        y[i] += t[toff + i]
        peak = max(peak, abs(t[toff + i]))
    return peak


def _kinematic_rows(kin: Any, nd: int, v: Any, voff: int, factor: float, tail: float,
                    out: Any, ooff: int) -> None:
    # The kinematic rows d/dt (θ̂, q̂) = (θ̂̇, q̂̇) of factor T⁻¹ B T v: out[ooff + i] =
    # kin[i] (v[voff + 3+N + i] factor) + kin[3+N + i] tail (tail = v's last coordinate times
    # factor, or 0), i < 3+N. The reference of the compiled intrinsic (``_intrinsics``).
    for i in range(nd):
        out[ooff + i] = kin[i] * (v[voff + nd + i] * factor) + kin[nd + i] * tail


def _intrinsics() -> tuple[Any, Any, Any]:
    # ``_dense_rows``, ``_accumulate`` and ``_kinematic_rows`` as numba intrinsics in LLVM
    # vectors of four rows (the same operations in the same order as the references: the same
    # numbers): numba does not SLP-vectorise, and its loop vectoriser on these 8-24-row
    # loops spends more on run-time alias and trip-count checks and scalar remainders than
    # on the arithmetic (≈ 70 of ≈ 100 ns per product at N = 8). dense_rows: the row blocks
    # four at a time, each block's sum in a register across the columns (v_c factor
    # broadcast once per column for the four); accumulate: lane maxima by compare and select
    # (numba's max); accumulate and kinematic: the last n mod 4 entries one by one. No
    # bounds checks: the caller (``_dense_series``) checks the extents, block ≥ count·stride,
    # v ≥ voff + count, rows ≥ roff + stride, y ≥ n, t ≥ toff + n values (kinematic: kin ≥
    # 2(3+N), v ≥ voff + 2(3+N), out ≥ ooff + 3+N).
    from llvmlite import ir  # type: ignore[import-untyped]
    from numba import types
    from numba.core import cgutils as numba_cgutils
    from numba.extending import intrinsic

    cgutils: Any = numba_cgutils  # numba's code-generation helpers (untyped)
    f64, i64 = ir.DoubleType(), ir.IntType(64)
    vec = ir.VectorType(f64, 4)
    lanes = ir.Constant(ir.VectorType(ir.IntType(32), 4), [0, 0, 0, 0])

    def const(n: int) -> Any:
        return ir.Constant(i64, n)

    def data(context: Any, builder: Any, signature: Any, args: Any, k: int,
             offset: Any = None) -> Any:
        # Pointer to element ``offset`` (default 0) of array argument k.
        start = context.make_array(signature.args[k])(context, builder, args[k]).data
        return start if offset is None else builder.gep(start, [offset])

    def splat(builder: Any, x: Any) -> Any:
        # x in every lane.
        one = builder.insert_element(ir.Constant(vec, ir.Undefined), x,
                                     ir.Constant(ir.IntType(32), 0))
        return builder.shuffle_vector(one, ir.Constant(vec, ir.Undefined), lanes)

    def vector_at(builder: Any, pointer: Any, i: Any) -> Any:
        # Pointer to the four doubles pointer[i] … pointer[i + 3].
        return builder.bitcast(builder.gep(pointer, [i]), vec.as_pointer())

    @intrinsic
    def dense_rows(typingctx: Any, block: Any, stride: Any, count: Any, v: Any, voff: Any,
                   factor: Any, rows: Any, roff: Any) -> Any:
        sig = types.void(block, stride, count, v, voff, factor, rows, roff)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            _, strd, cnt, _, voff, fac, _, roff = args
            pb = data(context, builder, signature, args, 0)
            pv = data(context, builder, signature, args, 3, voff)
            pr = data(context, builder, signature, args, 6, roff)
            sums = [cgutils.alloca_once(builder, vec) for _ in range(4)]

            def weight(c: Any) -> Any:
                # v_c factor in every lane.
                return splat(builder, builder.fmul(builder.load(builder.gep(pv, [c])), fac))

            def entries(c: Any, off: Any) -> Any:
                # Rows off … off + 3 of column c.
                return builder.load(vector_at(builder, pb, builder.add(builder.mul(c, strd), off)),
                                    align=8)

            def add(j: int, value: Any) -> None:
                builder.store(builder.fadd(builder.load(sums[j]), value), sums[j])

            groups = builder.lshr(cnt, const(2))
            top = builder.shl(groups, const(2))
            pair = builder.icmp_signed('>=', builder.sub(cnt, top), const(2))

            def blocks(k: int, first: Any) -> None:
                # Row blocks first … first + 4(k − 1) (k ≤ 4 sums in registers).
                offs = [builder.add(first, const(4 * j)) for j in range(k)]
                for j in range(k):
                    builder.store(ir.Constant(vec, [0.0] * 4), sums[j])
                with cgutils.for_range(builder, groups) as loop:
                    c = builder.shl(loop.index, const(2))
                    cs = [builder.add(c, const(i)) for i in range(4)]
                    ws = [weight(ci) for ci in cs]
                    for j in range(k):
                        t = [builder.fmul(entries(cs[i], offs[j]), ws[i]) for i in range(4)]
                        add(j, builder.fadd(builder.fadd(t[0], t[1]), builder.fadd(t[2], t[3])))
                with builder.if_then(pair):
                    c1 = builder.add(top, const(1))
                    w0, w1 = weight(top), weight(c1)
                    for j in range(k):
                        add(j, builder.fadd(builder.fmul(entries(top, offs[j]), w0),
                                            builder.fmul(entries(c1, offs[j]), w1)))
                single = builder.select(pair, builder.add(top, const(2)), top)
                with builder.if_then(builder.icmp_signed('<', single, cnt)):
                    w = weight(single)
                    for j in range(k):
                        add(j, builder.fmul(entries(single, offs[j]), w))
                for j in range(k):
                    builder.store(builder.load(sums[j]), vector_at(builder, pr, offs[j]),
                                  align=8)

            nb = builder.lshr(strd, const(2))
            full = builder.lshr(nb, const(2))
            with cgutils.for_range(builder, full) as loop:
                blocks(4, builder.shl(loop.index, const(4)))
            left = builder.and_(nb, const(3))
            for k in (1, 2, 3):
                with builder.if_then(builder.icmp_signed('==', left, const(k))):
                    blocks(k, builder.shl(full, const(4)))
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def accumulate(typingctx: Any, y: Any, t: Any, toff: Any, n: Any) -> Any:
        sig = types.float64(y, t, toff, n)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            py = data(context, builder, signature, args, 0)
            pt = data(context, builder, signature, args, 1, args[2])
            n = args[3]
            module = builder.module
            fabs4 = cgutils.get_or_insert_function(module, ir.FunctionType(vec, [vec]),
                                                   'llvm.fabs.v4f64')
            fabs1 = cgutils.get_or_insert_function(module, ir.FunctionType(f64, [f64]),
                                                   'llvm.fabs.f64')
            peak4 = cgutils.alloca_once_value(builder, ir.Constant(vec, [0.0] * 4))
            peak = cgutils.alloca_once_value(builder, ir.Constant(f64, 0.0))
            groups = builder.lshr(n, const(2))
            with cgutils.for_range(builder, groups) as loop:
                i = builder.shl(loop.index, const(2))
                ay = vector_at(builder, py, i)
                value = builder.load(vector_at(builder, pt, i), align=8)
                builder.store(builder.fadd(builder.load(ay, align=8), value), ay, align=8)
                mag = builder.call(fabs4, [value])
                old = builder.load(peak4)
                builder.store(builder.select(builder.fcmp_ordered('>', mag, old), mag, old),
                              peak4)
            peaks = builder.load(peak4)
            for lane in range(4):
                x = builder.extract_element(peaks, ir.Constant(ir.IntType(32), lane))
                old = builder.load(peak)
                builder.store(builder.select(builder.fcmp_ordered('>', x, old), x, old), peak)
            start = builder.shl(groups, const(2))
            with cgutils.for_range_slice(builder, start, n, const(1)) as (i, _):
                ay = builder.gep(py, [i])
                value = builder.load(builder.gep(pt, [i]))
                builder.store(builder.fadd(builder.load(ay), value), ay)
                mag = builder.call(fabs1, [value])
                old = builder.load(peak)
                builder.store(builder.select(builder.fcmp_ordered('>', mag, old), mag, old),
                              peak)
            return builder.load(peak)

        return sig, codegen

    @intrinsic
    def kinematic(typingctx: Any, kin: Any, nd: Any, v: Any, voff: Any, factor: Any,
                  tail: Any, out: Any, ooff: Any) -> Any:
        sig = types.void(kin, nd, v, voff, factor, tail, out, ooff)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            _, n, _, voff, fac, tl, _, ooff = args
            pk = data(context, builder, signature, args, 0)
            pv = data(context, builder, signature, args, 2, builder.add(voff, n))
            po = data(context, builder, signature, args, 6, ooff)
            pt = builder.gep(pk, [n])
            f4, t4 = splat(builder, fac), splat(builder, tl)

            def load4(p: Any, i: Any) -> Any:
                return builder.load(vector_at(builder, p, i), align=8)

            groups = builder.lshr(n, const(2))
            with cgutils.for_range(builder, groups) as loop:
                i = builder.shl(loop.index, const(2))
                value = builder.fadd(builder.fmul(load4(pk, i), builder.fmul(load4(pv, i), f4)),
                                     builder.fmul(load4(pt, i), t4))
                builder.store(value, vector_at(builder, po, i), align=8)
            start = builder.shl(groups, const(2))
            with cgutils.for_range_slice(builder, start, n, const(1)) as (i, _):
                value = builder.fadd(
                    builder.fmul(builder.load(builder.gep(pk, [i])),
                                 builder.fmul(builder.load(builder.gep(pv, [i])), fac)),
                    builder.fmul(builder.load(builder.gep(pt, [i])), tl))
                builder.store(value, builder.gep(po, [i]))
            return context.get_dummy_value()

        return sig, codegen

    return dense_rows, accumulate, kinematic


def _modal_operator(pack: Any, nm: int, dt: float, work: Any, block: Any, scale: Any,
                    r0: int, stride: int, joint: Any, lift: Any, modal: Any,
                    coefs: Any) -> None:
    # The operator of ``_modal_product`` (either layout, block rows r0 …): J's mode columns
    # (q̂, q̂̇) are M_full⁻¹ [f_θ; f_q] with f_θ = g sin φ (p·q̂) 1 − (W θ̇_c)(p·q̂̇) and
    # f_q = −K q̂ − D q̂̇ (force_jacobian), so
    # J u = [0; f_q/m_q] + L S⁻¹ (f_θ − α̃ p·f_q/m_q − 1 h·f_q/m_q) with the Schur complement S
    # and the lift L(θ̈) = [θ̈; −((α̃·θ̈) p + (Σθ̈) h)/m_q] (``_mass_solve``): three columns
    # L S⁻¹ e_i (lift, scaled h/T_i like B's rows) instead
    # of 2N, by block row (zero outside the dynamic rows). joint: B's columns θ̂, θ̂̇ and the
    # last (after E; the injected variant's L H lives in these columns only). modal (rows):
    # −K_j T_j/m_q, −D_j T_j/m_q, p_j T_j (q̂ and q̂̇ columns), h/T of the mode rows, φ, the
    # kinematic entries h T_{q̂̇ j}/T_{q̂ j} (for r0 = 0), p, h; coefs: g sin φ, W θ̇_c, α̃.
    nd = 3 + nm
    size = 2 * nd
    mq = pack[13]
    p = pack[_HEAD:_HEAD + nm]
    hv = pack[_HEAD + nm:_HEAD + 2 * nm]
    k = pack[_HEAD + 2 * nm:_HEAD + 3 * nm]
    damping = pack[_HEAD + 3 * nm:_HEAD + 4 * nm]
    columns = block[:(size + 1) * stride].reshape((size + 1, stride))
    for c in range(3):
        joint[c] = columns[c]
        joint[3 + c] = columns[nd + c]
    joint[6] = columns[size]
    inv_mq = 1.0 / mq
    a1, a2, a3 = work[0], work[1], work[2]
    o = nd - r0
    for c in range(3):
        dd1, dd2, dd3 = _solve3(work[30], work[31], work[32], work[33], work[34], work[35],
                                work[36], 1.0 if c == 0 else 0.0, 1.0 if c == 1 else 0.0,
                                1.0 if c == 2 else 0.0)
        ald = a1 * dd1 + a2 * dd2 + a3 * dd3
        sdd = dd1 + dd2 + dd3
        for i in range(stride):
            lift[c, i] = 0.0
        lift[c, o] = dd1 * (dt / scale[nd])
        lift[c, o + 1] = dd2 * (dt / scale[nd + 1])
        lift[c, o + 2] = dd3 * (dt / scale[nd + 2])
        for j in range(nm):
            lift[c, o + 3 + j] = (-(ald * p[j] + sdd * hv[j]) * inv_mq
                                  * (dt / scale[nd + 3 + j]))
    for j in range(nm):
        modal[0, j] = -k[j] * scale[3 + j] * inv_mq
        modal[1, j] = -damping[j] * scale[nd + 3 + j] * inv_mq
        modal[2, j] = p[j] * scale[3 + j]
        modal[3, j] = p[j] * scale[nd + 3 + j]
        modal[4, j] = dt / scale[nd + 3 + j]
        modal[6, j] = dt * (scale[nd + 3 + j] / scale[3 + j])
        modal[7, j] = p[j]
        modal[8, j] = hv[j]
    coefs[0] = work[21]
    coefs[1], coefs[2], coefs[3] = work[15], work[16], work[17]
    coefs[4], coefs[5], coefs[6] = a1, a2, a3


def _modal_product(joint: Any, lift: Any, modal: Any, coefs: Any, kin: Any, r0: int,
                   first: bool, v: Any, factor: float, rows: Any, out: Any) -> None:
    # out = factor T⁻¹ B T v by ``_modal_operator``'s form: the six joint columns (and the
    # last while v's last coordinate is not 0) dense over the block rows (rows = out[r0:…]),
    # the 2N mode columns by four projections and the three lifted columns, the kinematic
    # rows from kin (r0 > 0) or, for r0 = 0, the q̂ rows' entries h T/T. O(N). Few arguments
    # (the per-mode vectors are the rows of modal): the compiler inlines the call.
    nm = modal.shape[1]
    nd = 3 + nm
    size = 2 * nd
    stride = rows.shape[0]
    v0, v1, v2 = v[0] * factor, v[1] * factor, v[2] * factor
    v3, v4, v5 = v[nd] * factor, v[nd + 1] * factor, v[nd + 2] * factor
    pr = 0.0
    hr = 0.0
    sq = 0.0
    sdq = 0.0
    for j in range(nm):
        vq = v[3 + j]
        vdq = v[nd + 3 + j]
        f = (modal[0, j] * vq + modal[1, j] * vdq) * factor
        modal[5, j] = f
        pr += modal[7, j] * f
        hr += modal[8, j] * f
        sq += modal[2, j] * vq
        sdq += modal[3, j] * vdq
    sq *= factor
    sdq *= factor
    axial = coefs[0] * sq
    q1 = axial - coefs[1] * sdq - coefs[4] * pr - hr
    q2 = axial - coefs[2] * sdq - coefs[5] * pr - hr
    q3 = axial - coefs[3] * sdq - coefs[6] * pr - hr
    for i in range(stride):
        rows[i] = (((joint[0, i] * v0 + joint[1, i] * v1) + (joint[2, i] * v2 + joint[3, i] * v3))
                   + ((joint[4, i] * v4 + joint[5, i] * v5)
                      + ((lift[0, i] * q1 + lift[1, i] * q2) + lift[2, i] * q3)))
    last = 0.0
    if first:
        last = v[size] * factor
        for i in range(stride):
            rows[i] += joint[6, i] * last
    for j in range(nm):
        out[nd + 3 + j] += modal[4, j] * modal[5, j]
    if r0 > 0:
        for i in range(nd):
            out[i] = kin[i] * (v[nd + i] * factor) + kin[nd + i] * last
    else:
        for j in range(nm):
            out[3 + j] += modal[6, j] * (v[nd + 3 + j] * factor)
    out[size] = 0.0


def _exp_action(pack: Any, nm: int, dt: float, work: Any, block: Any, kin: Any, norm: float,
                col: float, scale: Any, y: Any, scratch: Any) -> None:
    # y = exp(B) e_last by s sub-intervals of the Taylor series of degree ≤ m (Al-Mohy &
    # Higham [2], Algorithm 3.2 without shift) on the balanced T⁻¹ B T (T = D E, powers of
    # two: exact), exp(B) e_last = T exp(T⁻¹ B T) e_last / e. ``_augmented``'s T⁻¹ B T (E = 1)
    # and its column norms (norm over the columns of J, col the last one's) give the norm; the
    # products are dense (``_dense_series``) up to _DENSE_MODES modes, O(N)
    # (``_lifted_series``) above.
    degrees = pack[pack.shape[0] - 64:pack.shape[0] - 32]
    theta = pack[pack.shape[0] - 32:]
    nd = 3 + nm
    size = 2 * nd
    width = size + 1
    last = size
    r0, stride = _layout(nm, pack[21] > 0.5)
    rows = size - r0
    # The column h g of a large right-hand side (a diverging printed-sign observer) would set
    # the norm alone: shrink it by a power of two e to the size of the rest (E = diag(1, …,
    # 1, e)).
    base = size * stride
    e = 1.0
    if norm > 0.0 and col > norm:
        # np.log2: numba < 0.60 has no math.log2.
        e = 2.0 ** -math.ceil(np.log2(col / norm))
        for i in range(rows):
            block[base + i] *= e
        if r0 > 0:
            for i in range(nd):
                kin[nd + i] *= e
    norm = max(norm, col * e)
    if not math.isfinite(norm):
        for i in range(width):
            y[i] = math.nan
        return
    # Fewest matrix-vector products m·s with ‖T⁻¹BT‖₁/s ≤ θ_m (in floating point: for small
    # m, s overflows an integer).
    best_m, best_s = 0, 1.0
    if norm > 0.0:
        best_cost = math.inf
        for index in range(degrees.shape[0]):
            s = max(np.ceil(norm / theta[index]), 1.0)
            if degrees[index] * s < best_cost:
                best_cost, best_m, best_s = degrees[index] * s, int(degrees[index]), s
    substeps = int(best_s)
    for i in range(width):
        y[i] = 0.0
    y[last] = 1.0
    if nm > _DENSE_MODES:
        # The lifted operator's views only here: each costs numba reference counting (and a
        # reshape call), ≈ 0.17 µs per update at N = 8 when made on the dense path too.
        vector = stride + width
        lo = 2 * vector
        joint = scratch[lo:lo + 7 * stride].reshape((7, stride))
        lift = scratch[lo + 7 * stride:lo + 10 * stride].reshape((3, stride))
        modal = scratch[lo + 10 * stride:lo + 10 * stride + 9 * nm].reshape((9, nm))
        coefs = scratch[lo + 10 * stride + 9 * nm:lo + 10 * stride + 9 * nm + 7]
        _modal_operator(pack, nm, dt, work, block, scale, r0, stride, joint, lift, modal,
                        coefs)
        _lifted_series(joint, lift, modal, coefs, block, kin, r0, stride, best_m, substeps, y,
                       scratch[:vector], scratch[vector:2 * vector])
    else:
        _dense_series(block, kin, r0, stride, best_m, substeps, y, scratch)
    for i in range(last):
        y[i] *= scale[i] / e


def _converged(c1: float, c2: float, bound: float, y: Any) -> bool:
    # AMH's test c1 + c2 ≤ u ‖y‖∞ on two successive terms' norms, ‖y‖∞ evaluated only once
    # the bound ‖y‖∞ ≤ bound (the sum of the terms' norms, widened for its rounding) lets it
    # pass: the same decisions at a fraction of the passes over y.
    if c1 + c2 > _TOLERANCE * bound * (1.0 + 1e-12):
        return False
    f_norm = 0.0
    for i in range(y.shape[0]):
        f_norm = max(f_norm, abs(y[i]))
    return c1 + c2 <= _TOLERANCE * f_norm


def _dense_series(block: Any, kin: Any, r0: int, stride: int, best_m: int, substeps: int,
                  y: Any, scratch: Any) -> None:
    # y ← exp(T⁻¹ B T) y by ``substeps`` Taylor series of degree ≤ best_m (``_exp_action``)
    # with the dense products: ``_dense_rows`` over the block rows, ``_kinematic_rows`` from
    # the kinematic rows' entries kin when r0 = 3+N > 0. The terms in the two halves of
    # scratch[:2 (stride + width)], by offsets (cur, nxt) swapped after each product:
    # integers, not array views, which numba would count references of at every term.
    width = y.shape[0]
    size = width - 1
    nd = size // 2
    vector = stride + width
    base = size * stride
    if (block.shape[0] < width * stride or scratch.shape[0] < 2 * vector
            or (r0 > 0 and kin.shape[0] < size)):
        raise IndexError('observer kernel: work array too short')
    cur, nxt = 0, vector
    for step in range(substeps):
        c1 = 0.0
        for i in range(width):
            scratch[cur + i] = y[i]
            c1 = max(c1, abs(y[i]))
        bound = c1
        # Each term's last coordinate is 0 after the first product (B's last row is zero):
        # the last column only in the first.
        count = width
        for k in range(1, best_m + 1):
            factor = 1.0 / (substeps * k)
            if step == 0 and k == 1:
                # B e_last: the last column (what ``_dense_rows`` gives, without the zeros).
                for i in range(stride):
                    scratch[nxt + r0 + i] = block[base + i] * factor
                if r0 > 0:
                    for i in range(nd):
                        scratch[nxt + i] = kin[nd + i] * factor
            else:
                _dense_rows(block, stride, count, scratch, cur, factor, scratch, nxt + r0)
                if r0 > 0:
                    # The kinematic rows d/dt (θ̂, q̂) = (θ̂̇, q̂̇): two entries each.
                    tail = scratch[cur + size] * factor if count > size else 0.0
                    _kinematic_rows(kin, nd, scratch, cur, factor, tail, scratch, nxt)
            scratch[nxt + size] = 0.0
            count = size
            c2 = _accumulate(y, scratch, nxt, size)
            cur, nxt = nxt, cur
            bound += c2
            if _converged(c1, c2, bound, y):
                break
            c1 = c2


def _lifted_series(joint: Any, lift: Any, modal: Any, coefs: Any, block: Any, kin: Any,
                   r0: int, stride: int, best_m: int, substeps: int, y: Any, term: Any,
                   nxt: Any) -> None:
    # ``_dense_series`` with ``_modal_product``'s O(N) products (``_modal_operator``'s form),
    # the terms in term and nxt (copied: the product's views of nxt are made once).
    width = y.shape[0]
    size = width - 1
    nd = size // 2
    base = size * stride
    rows = nxt[r0:r0 + stride]
    for step in range(substeps):
        c1 = 0.0
        for i in range(width):
            term[i] = y[i]
            c1 = max(c1, abs(y[i]))
        bound = c1
        for k in range(1, best_m + 1):
            factor = 1.0 / (substeps * k)
            if step == 0 and k == 1:
                for i in range(stride):
                    rows[i] = block[base + i] * factor
                if r0 > 0:
                    for i in range(nd):
                        nxt[i] = kin[nd + i] * factor
                nxt[size] = 0.0
            else:
                _modal_product(joint, lift, modal, coefs, kin, r0, k == 1, term, factor, rows,
                               nxt)
            for i in range(size):
                term[i] = nxt[i]
            term[size] = 0.0
            c2 = _accumulate(y, nxt, 0, size)
            bound += c2
            if _converged(c1, c2, bound, y):
                break
            c1 = c2


def _estimate_terms(pack: Any, nm: int, x: Any, tc: Any, dc: Any, tau: Any, work: Any,
                    fq: Any, out: Any, offset: int) -> None:
    # Estimate at the new sample: θ̂̈, q̂̈ (accelerations with θ_c, θ̇_c and the injection), then
    # the force-summation root loads over the observer's beam with its kinematics at θ_c and
    # α̃̇(θ_c, θ̂̇)·θ̂̇ (ArmBeamModel.root_loads of x̂ with θ̂ replaced by θ_c), and F̂ (A16-A18).
    nd = 3 + nm
    l1, l2 = pack[0], pack[1]
    g, m0, s1, ei = pack[9], pack[10], pack[11], pack[18]
    beam_weight = pack[20] > 0.5
    p = pack[_HEAD:_HEAD + nm]
    hv = pack[_HEAD + nm:_HEAD + 2 * nm]
    _frozen_terms(pack, nm, x, tc, dc, tau, work)
    for i in range(nm):
        fq[i] = work[64 + i]
    _mass_solve(pack, nm, work, work[18], work[19], work[20], fq, out, offset)
    a1, a2, a3 = work[0], work[1], work[2]
    d1, d2, d3 = x[nd], x[nd + 1], x[nd + 2]
    ad1, ad2 = _alpha_dot(l1, l2, work[26], work[27], d2, d3)
    ald_v = ad1 * d1 + ad2 * d2
    shear, moment = _root(pack, p, hv, a1, a2, a3, out[offset], out[offset + 1],
                          out[offset + 2], ald_v, out, offset + 3)
    if beam_weight:
        pc3 = work[25]
        shear += m0 * g * pc3
        moment += s1 * g * pc3
    root_moment = -moment
    out[offset + nd] = root_moment
    out[offset + nd + 1] = shear
    u2, u3 = root_moment / ei, shear / ei
    out[offset + nd + 2] = -ei * u2 + ei * u3 * a1
    out[offset + nd + 3] = -ei * u2 + ei * u3 * a2
    out[offset + nd + 4] = -ei * u2 + ei * u3 * a3


def _update_into(pack: Any, lgain: Any, scale: Any, sample: Any, x: Any, out: Any,
                 work: Any) -> None:
    # ``_update`` with its scratch in work (length ``_work_size(N)``, any contents): no
    # allocation.
    size = x.shape[0]
    nd = size // 2
    nm = nd - 3
    width = size + 1
    _, stride = _layout(nm, True)
    frozen = work[:64 + nm]
    lo = 64 + nm
    fq, mid = work[lo:lo + nm], work[lo + nm:lo + nm + 6]
    lo += nm + 6
    block = work[lo:lo + stride * width]
    lo += stride * width
    kin, rinv = work[lo:lo + size], work[lo + size:lo + 2 * size]
    y = work[lo + 2 * size:lo + 2 * size + width]
    scratch = work[lo + 2 * size + width:]
    dt = sample[0]
    # θ, θ̇ at the interval's midpoint: the mean of the two samples (as the numpy path).
    for i in range(3):
        mid[i] = 0.5 * (sample[1 + i] + sample[10 + i])
        mid[3 + i] = 0.5 * (sample[4 + i] + sample[13 + i])
    if dt > 0.0:
        norm, col = _augmented(pack, lgain, nm, x, dt, mid[:3], mid[3:], sample[7:10], scale,
                               frozen, fq, block, kin, rinv)
        _exp_action(pack, nm, dt, frozen, block, kin, norm, col, scale, y, scratch)
        for i in range(size):
            out[i] = x[i] + y[i]
    else:
        for i in range(size):
            out[i] = x[i]
    _estimate_terms(pack, nm, out[:size], sample[10:13], sample[13:16], sample[16:19], frozen,
                    fq, out, size)


def _update(pack: Any, lgain: Any, scale: Any, sample: Any, x: Any, out: Any) -> None:
    # One Observer.update after validation: sample = [h, θ_k(3), θ̇_k(3), τ_held(3),
    # θ_k+1(3), θ̇_k+1(3), τ_estimate(3)]; h ≤ 0 skips the step (first sample). out = [x̂(2n), θ̂̈(3),
    # q̂̈(N), EI û''(0), EI û'''(0), F̂(3)]. ``_update_into`` with a work array of its own.
    _update_into(pack, lgain, scale, sample, x, out, np.empty(_work_size(x.shape[0] // 2 - 3)))


def _update_many(pack: Any, lgain: Any, scale: Any, samples: Any, x: Any, outs: Any) -> None:
    # ``_update`` for each row of samples in turn, each from the state the previous one left,
    # with one work array. One call site, used for single updates too (K = 1): the compiler
    # may optimise a callee differently at different call sites, and the batch must equal the
    # single updates bit for bit.
    size = x.shape[0]
    work = np.empty(_work_size(size // 2 - 3))
    state = np.empty(size)
    for i in range(size):
        state[i] = x[i]
    for k in range(samples.shape[0]):
        _update_into(pack, lgain, scale, samples[k], state, outs[k], work)
        for i in range(size):
            state[i] = outs[k, i]


_COMPILED: dict[str, Any] = {}


def _compiled() -> Any:
    if not _COMPILED:
        from numba import njit

        # Compile the helpers into the kernel (they are called by their module-level names);
        # the model terms are those of `flexbeam_sim.model.compiled`, inlined.
        global _alpha, _alpha_dot, _coriolis, _gravity, _projections, _residual, _root
        global _schur_adjugate, _solve3, _trig, _w_rate, _weight
        terms = model_terms()
        _alpha, _alpha_dot, _coriolis = terms['alpha'], terms['alpha_dot'], terms['coriolis']
        _gravity, _residual, _root = terms['gravity'], terms['residual'], terms['root']
        _projections = terms['projections']
        _schur_adjugate, _solve3, _trig = (terms['schur_adjugate'], terms['solve3'],
                                           terms['trig'])
        _w_rate, _weight = terms['w_rate'], terms['weight']
        global _frozen_terms, _schur_inverse, _mass_solve, _augmented, _balance, _exp_action
        global _estimate_terms, _scaling, _layout, _work_size
        global _column, _update_into, _modal_operator, _modal_product, _dense_rows, _accumulate
        global _converged, _dense_series, _lifted_series, _kinematic_rows
        _dense_rows, _accumulate, _kinematic_rows = _intrinsics()
        _layout = njit(cache=True)(_layout)
        _modal_operator = njit(cache=True)(_modal_operator)
        _modal_product = njit(cache=True)(_modal_product)
        _work_size = njit(cache=True)(_work_size)
        _column = njit(cache=True)(_column)
        _schur_inverse = njit(cache=True)(_schur_inverse)
        _frozen_terms = njit(cache=True)(_frozen_terms)
        _mass_solve = njit(cache=True)(_mass_solve)
        _augmented = njit(cache=True)(_augmented)
        _balance = njit(cache=True)(_balance)
        _exp_action = njit(cache=True)(_exp_action)
        _converged = njit(cache=True)(_converged)
        _dense_series = njit(cache=True)(_dense_series)
        _lifted_series = njit(cache=True)(_lifted_series)
        _estimate_terms = njit(cache=True)(_estimate_terms)
        _scaling = njit(cache=True)(_scaling)
        global _update
        _update_into = njit(cache=True)(_update_into)
        _update = njit(cache=True)(_update)
        _COMPILED['many'] = njit(cache=True)(_update_many)
        _COMPILED['scaling'] = _scaling
    return _COMPILED['many'], _COMPILED['scaling']


class ObserverKernel:
    """
    The compiled observer update of one model and gain set (see `update_kernel`).

    ``kernel(sample, x, out)`` is one update; ``kernel.many(samples, x, outs)`` runs the rows
    of ``samples`` (K, 19) in turn in one call, row k starting from the state row k − 1 left
    in ``outs`` (K, 3(3+N)+5): the same numbers as K single calls, bit for bit.
    """

    def __init__(self, many: Any, constants: tuple[FloatArray, ...]) -> None:
        self._many = many
        self._pack, self._lgain, self._scale = constants

    def __call__(self, sample: FloatArray, x: FloatArray, out: FloatArray) -> None:
        """One update: out = [x̂, θ̂̈, q̂̈, EI û''(0), EI û'''(0), F̂] from sample and x̂."""
        self._many(self._pack, self._lgain, self._scale, sample[None, :], x, out[None, :])

    def many(self, samples: FloatArray, x: FloatArray, outs: FloatArray) -> None:
        """Rows of ``samples`` in turn from x̂ into the rows of ``outs`` (C-contiguous)."""
        self._many(self._pack, self._lgain, self._scale, samples, x, outs)


def update_kernel(model: ArmBeamModel, sign: float, kp: FloatArray, kd: FloatArray,
                  gain: FloatArray | None,
                  design_positions: FloatArray) -> ObserverKernel | None:
    """
    Compiled observer update ``kernel(sample, x̂, out)``, or None when not available.

    Parameters
    ----------
    model : ArmBeamModel
        The observer's model (paper kinematics; beam weight and damping allowed).
    sign : float
        Injection sign s of eq. 23 (+1 corrected, −1 printed).
    kp, kd : numpy.ndarray
        Injection gains kp [N m/rad], kd [N m s/rad], shape (3,).
    gain : numpy.ndarray or None
        L of the ``injected`` variant, shape (2(3+N), 6), or None for ``paper``.
    design_positions : numpy.ndarray
        θd [rad], where the fixed diagonal balancing of the exponential is computed.

    Returns
    -------
    ObserverKernel or None
        ``kernel(sample, x, out)`` with sample = [h [s], θ_k, θ̇_k, τ_held, θ_k+1, θ̇_k+1,
        τ_estimate] (19 values; h ≤ 0: no step; the step uses the midpoint means) and
        out = [x̂ after the step (2(3+N)), θ̂̈ (3), q̂̈ (N), EI û''(0) [N m], EI û'''(0) [N],
        F̂ (3) [N m]] at the second (θ, θ̇, τ). None
        without numba, with ``FLEXBEAM_COMPILED=0``, or for a model with floating-frame or
        stiffening terms.
    """
    if not available() or model.params.floating_frame or model.params.geometric_stiffening:
        return None
    many, scaling = _compiled()
    pack = _pack(model, sign, np.asarray(kp, dtype=float), np.asarray(kd, dtype=float),
                 gain is not None)
    size = model.n_state
    lgain = (np.zeros(6 * size) if gain is None
             else np.ascontiguousarray(gain, dtype=float).reshape(-1))
    # The fixed balancing at the design pose θd (arm at rest, static sag); compiles (or loads
    # the cache) now, not inside the first sample.
    theta_d = np.asarray(design_positions, dtype=float)
    x_d = model.state(theta_d, model.locked_static_deflection(theta_d))
    scale = np.empty(size + 1)
    scaling(pack, lgain, x_d, theta_d, scale)
    samples = np.zeros((2, 19))
    samples[:, 0] = 1e-3
    kernel = ObserverKernel(many, (pack, lgain, scale))
    kernel.many(samples, np.zeros(size), np.empty((2, size + model.n_dof + 5)))
    kernel(samples[0], np.zeros(size), np.empty(size + model.n_dof + 5))
    return kernel

r"""Compiled (numba) observer update (eqs. 23-25), paper kinematics only.

`flexbeam_observer.observer.Observer` integrates the observer over one sample interval with
the exponential step x̂ ← x̂ + h φ1(hJ) g(x̂) of the frozen affine system (coefficients at the
measured θ_c, θ̇_c, torque held), then evaluates the estimate's accelerations, root loads and
F̂ at the new sample. Its numpy path builds J = ∂g/∂x̂ from ``ArmBeamModel.generalized_forces``
and ``force_jacobian`` and exponentiates the augmented matrix with ``scipy.linalg.expm``; this
module computes the same step in compiled code:

* the frozen right-hand side r and its coefficients, and M⁻¹ by the Schur complement of
  M_qq = m_q I: the model kernel's `joint_terms`, `schur` and `solve`
  (`flexbeam_sim.model.compiled`, the compiled `ArmBeamModel`), with the injection of eq. 23;
* exp(B) e with B = [[hJ, hg], [0, 0]] by its truncated Taylor series on s sub-intervals
  (Al-Mohy & Higham's action of the matrix exponential [2]) after an exact power-of-two
  diagonal balancing of B (Parlett-Reinsch, once per observer at θd, plus a power of two on
  the hg column when it dominates). It needs only matrix-vector products over the rows of B
  that are not trivial (the 3+N dynamic rows; the kinematic rows d/dt (θ̂, q̂) = (θ̂̇, q̂̇) have
  two entries each; the injected variant's L H fills every row). The truncation is at the
  unit round-off (2⁻⁵³), so the step is the exact solution of the frozen problem to
  round-off, not another integrator (degree ≤ 40, see ``_THETA``);
* the estimate: accelerations at the new sample, the force-summation root loads EI û''(0),
  EI û'''(0) (the model kernel's `root_loads`) and F̂ (A16-A18).

Entry point for compiled callers: ``update_into(pack, lgain, scale, sample, x, out, work)``
with a work array of ``work_size(N)`` values (any contents; no allocation). Checked against
the numpy path to 1e-12 in ``tests/observer/test_compiled_observer.py``.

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

from flexbeam_sim.model import compiled as model_kernel
from flexbeam_sim.model.compiled import (
    joint_terms,
    packed_constants,
    root_loads,
    schur,
    solve,
    solve3,
    unpack,
)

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

# The packed constants: the injection sign s, the injected flag, kp (3), kd (3), the degrees
# m and their θ_m (32 each), then the model's `packed_constants`.
_HEAD = 72
# The frozen terms' work array: the model kernel's terms array, then r_q from _RQ.
_RQ = 64
# Unsigned index offsets (`_dense_rows`).
_U1, _U2, _U3 = np.uint64(1), np.uint64(2), np.uint64(3)


def _pack(model: ArmBeamModel, sign: float, kp: FloatArray, kd: FloatArray,
          injected: bool) -> FloatArray:
    return np.concatenate(([sign, float(injected)], kp, kd, _DEGREES, _THETA,
                           packed_constants(model))).astype(float)


def _frozen_terms(pack: Any, model: Any, x: Any, tc: Any, dc: Any, tau: Any,
                  work: Any) -> None:
    # The observer's frozen system at θ_c = tc, θ̇_c = dc: the model's terms and right-hand
    # side r at x̂ with joint_force = s(kd(θ̂̇ − θ̇_c) + kp(θ̂ − θ_c)) (eq. 23, the sign s
    # corrected or printed) into work and work[_RQ:_RQ + N], then the Schur complement.
    c, mu, mu1, p, _, k, damping, beam_weight, _, _, _, _ = model
    nd = x.shape[0] // 2
    joint_terms(c, mu1, p, k, damping, beam_weight, x, tc, 0, dc, 0, tau, work, work, _RQ)
    sign = pack[0]
    for i in range(3):
        work[18 + i] -= sign * (pack[5 + i] * (x[nd + i] - dc[i]) + pack[2 + i] * (x[i] - tc[i]))
    schur(c, mu, work, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _layout(nm: int, injected: bool) -> tuple[int, int]:
    # Rows of B held dense, r0 … 2(3+N) − 1, and their column stride (padded to a multiple of
    # four: whole vectors in ``_dense_rows``). Paper: the 3+N dynamic rows (the kinematic rows
    # d/dt (θ̂, q̂) = (θ̂̇, q̂̇) have two entries each, kept in ``kin``); injected: every row
    # (L H fills the kinematic rows too).
    nd = 3 + nm
    r0 = 0 if injected else nd
    return r0, 4 * ((2 * nd - r0 + 3) // 4)


def work_size(nm: int) -> int:
    """Length of the work array of `update_into` for N = nm modes (either variant)."""
    nd = 3 + nm
    width = 2 * nd + 1
    _, stride = _layout(nm, True)
    return _RQ + nm + 6 + stride * width + 4 * nd + width + 2 * (stride + width)


def _column(c: Any, p: Any, hv: Any, work: Any, f1: float, f2: float, f3: float, pr: float,
            hr: float, extra: float, block: Any, base: int) -> None:
    # One column of M⁻¹ f (`solve`) for the columns of B whose mode part is f_q = c e_j or
    # −p α̃̇_j: the caller gives pr = p·f_q/m_q, hr = h·f_q/m_q and extra (q̈ = −((α̃·θ̈ + extra)
    # p + (Σθ̈) h)/m_q) and adds c/m_q on row j. θ̈ into block[base + i], q̈ from base + 3.
    a1, a2, a3 = work[0], work[1], work[2]
    dd1, dd2, dd3 = solve3(work, f1 - (a1 * pr + hr), f2 - (a2 * pr + hr), f3 - (a3 * pr + hr))
    block[base] = dd1
    block[base + 1] = dd2
    block[base + 2] = dd3
    ald = a1 * dd1 + a2 * dd2 + a3 * dd3 + extra
    sdd = dd1 + dd2 + dd3
    inv_mq = 1.0 / c[13]
    for j in range(p.shape[0]):
        block[base + 3 + j] = -(ald * p[j] + sdd * hv[j]) * inv_mq


def _augmented(pack: Any, model: Any, lgain: Any, x: Any, dt: float, tc: Any, dc: Any,
               tau: Any, scale: Any, work: Any, block: Any, kin: Any,
               rinv: Any) -> tuple[float, float]:
    # T⁻¹ B T of B = [[h J, h g(x̂)], [0, 0]] (Observer._jacobian, paper kinematics),
    # T = diag(scale, 1): rows r0 … 2(3+N) − 1 (``_layout``) column-major in block
    # (block[c stride + i] = row r0 + i, column c; the padding rows zero) and, for r0 = 3+N,
    # the kinematic rows' entries in kin (kin[i] at column 3+N+i, kin[3+N+i] at the last).
    c, _, _, p, hv, k, damping, _, _, _, _, _ = model
    nm = p.shape[0]
    nd = 3 + nm
    size = 2 * nd
    width = size + 1
    injected = pack[1] > 0.5
    r0, stride = _layout(nm, injected)
    sign = pack[0]
    kp, kd = pack[2:5], pack[5:8]
    # p·p/m_q, p·h/m_q: the model's constants.
    m0, s1, mq, pp, ph = c[10], c[11], c[13], c[14], c[15]
    _frozen_terms(pack, model, x, tc, dc, tau, work)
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
        _column(c, p, hv, work, f if j == 0 else 0.0, f if j == 1 else 0.0,
                f if j == 2 else 0.0, 0.0, 0.0, 0.0, block, j * stride + o)
    for j in range(nm):
        # q̂_j: −K_j on mode row j, the weight's axial part g sin φ p_j on every joint row.
        f = axial_coef * p[j]
        base = (3 + j) * stride + o
        _column(c, p, hv, work, f, f, f, -k[j] * p[j] / mq, -k[j] * hv[j] / mq, 0.0, block,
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
        _column(c, p, hv, work, f1, f2, f3, -pp * ald[j], -ph * ald[j], ald[j],
                block, (nd + j) * stride + o)
    for j in range(nm):
        # q̂̇_j: −(W θ̇_c) p_j on the joints, −D_j on mode row j.
        base = (nd + 3 + j) * stride + o
        _column(c, p, hv, work, -work[15] * p[j], -work[16] * p[j], -work[17] * p[j],
                -damping[j] * p[j] / mq, -damping[j] * hv[j] / mq, 0.0, block, base)
        block[base + 3 + j] -= damping[j] / mq
    # g's dynamic part M⁻¹ r(x̂).
    solve(c, p, hv, work, work[18], work[19], work[20], work, _RQ, block, size * stride + o)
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
    r0, stride = _layout(nm, pack[1] > 0.5)
    zero = np.zeros(3)
    for i in range(width):
        scale[i] = 1.0
    block = np.empty(stride * width)
    kin = np.empty(size)
    _augmented(pack, unpack(pack[_HEAD:]), lgain, x, 1e-3, tc, zero, zero, scale,
               np.empty(_RQ + nm), block, kin, np.empty(size))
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
    # columns of the column-major block, for i < stride (a multiple of four): four rows at a
    # time, their sums in four registers. The block's indices are unsigned: numba then has no
    # negative-index wraparound to compute per load (docs/performance.md).
    step = np.uint64(stride)
    for i in range(0, stride, 4):
        e = np.uint64(i)
        a0 = a1 = a2 = a3 = 0.0
        for c in range(count):
            w = v[voff + c] * factor
            a0 += block[e] * w
            a1 += block[e + _U1] * w
            a2 += block[e + _U2] * w
            a3 += block[e + _U3] * w
            e += step
        rows[roff + i] = a0
        rows[roff + i + 1] = a1
        rows[roff + i + 2] = a2
        rows[roff + i + 3] = a3


def _accumulate(y: Any, t: Any, toff: int, n: int) -> float:
    # y[:n] += t[toff:toff + n] and the largest |t_i| (the next term's norm ‖·‖∞ for AMH's
    # test; a NaN is passed over, as max(c, |t_i|) does). Unsigned indices (`_dense_rows`).
    peak = 0.0
    k = np.uint64(toff)
    for i in range(n):
        value = t[k]
        y[i] += value
        peak = max(peak, abs(value))
        k += _U1
    return peak


def _kinematic_rows(kin: Any, nd: int, v: Any, voff: int, factor: float, tail: float,
                    out: Any, ooff: int) -> None:
    # The kinematic rows d/dt (θ̂, q̂) = (θ̂̇, q̂̇) of factor T⁻¹ B T v: out[ooff + i] =
    # kin[i] (v[voff + 3+N + i] factor) + kin[3+N + i] tail (tail = v's last coordinate times
    # factor, or 0), i < 3+N. Unsigned indices (`_dense_rows`).
    a, b, r = np.uint64(voff + nd), np.uint64(nd), np.uint64(ooff)
    for i in range(nd):
        out[r] = kin[i] * (v[a] * factor) + kin[b] * tail
        a += _U1
        b += _U1
        r += _U1


def _exp_action(pack: Any, nm: int, block: Any, kin: Any, norm: float, col: float, scale: Any,
                y: Any, scratch: Any) -> None:
    # y = exp(B) e_last by s sub-intervals of the Taylor series of degree ≤ m (Al-Mohy &
    # Higham [2], Algorithm 3.2 without shift) on the balanced T⁻¹ B T (T = D E, powers of
    # two: exact), exp(B) e_last = T exp(T⁻¹ B T) e_last / e. ``_augmented``'s T⁻¹ B T (E = 1)
    # and its column norms (norm over the columns of J, col the last one's) give the norm.
    degrees, theta = pack[8:40], pack[40:72]
    nd = 3 + nm
    size = 2 * nd
    width = size + 1
    last = size
    r0, stride = _layout(nm, pack[1] > 0.5)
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


def _estimate_terms(pack: Any, model: Any, x: Any, tc: Any, dc: Any, tau: Any, work: Any,
                    out: Any, offset: int) -> None:
    # The estimate at the new sample: θ̂̈, q̂̈ (accelerations with θ_c, θ̇_c and the injection),
    # the force-summation root loads of the observer's beam with its kinematics at θ_c
    # (ArmBeamModel.root_loads of x̂ with theta_c) and F̂ = −EI û''(0) 1 + EI û'''(0) α̃(θ_c).
    c, _, _, p, hv, _, _, beam_weight, _, _, _, _ = model
    nd = x.shape[0] // 2
    _frozen_terms(pack, model, x, tc, dc, tau, work)
    solve(c, p, hv, work, work[18], work[19], work[20], work, _RQ, out, offset)
    moment, shear = root_loads(c, p, hv, beam_weight, False, False, x, work, out, offset)
    out[offset + nd] = moment
    out[offset + nd + 1] = shear
    for i in range(3):
        out[offset + nd + 2 + i] = -moment + shear * work[i]


def update_into(pack: Any, lgain: Any, scale: Any, sample: Any, x: Any, out: Any,
                work: Any) -> None:
    """
    One `Observer.update` after validation, from x̂ into out (compiled after `compile_kernels`).

    sample = [h, θ_k (3), θ̇_k (3), τ_held (3), θ_k+1 (3), θ̇_k+1 (3), τ_estimate (3)]; h ≤ 0
    skips the step (first sample). out = [x̂ (2(3+N)), θ̂̈ (3), q̂̈ (N), EI û''(0), EI û'''(0),
    F̂ (3)]. pack, lgain, scale: `ObserverKernel`'s; work: `work_size(N)` values, any
    contents.
    """
    model = unpack(pack[_HEAD:])
    size = x.shape[0]
    nd = size // 2
    nm = nd - 3
    width = size + 1
    _, stride = _layout(nm, True)
    frozen = work[:_RQ + nm]
    lo = _RQ + nm
    mid = work[lo:lo + 6]
    lo += 6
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
        norm, col = _augmented(pack, model, lgain, x, dt, mid[:3], mid[3:], sample[7:10], scale,
                               frozen, block, kin, rinv)
        _exp_action(pack, nm, block, kin, norm, col, scale, y, scratch)
        for i in range(size):
            out[i] = x[i] + y[i]
    else:
        for i in range(size):
            out[i] = x[i]
    _estimate_terms(pack, model, out[:size], sample[10:13], sample[13:16], sample[16:19], frozen,
                    out, size)


def _update_many(pack: Any, lgain: Any, scale: Any, samples: Any, x: Any, outs: Any) -> None:
    # `update_into` for each row of samples in turn, each from the state the previous one
    # left, with one work array.
    size = x.shape[0]
    work = np.empty(work_size(size // 2 - 3))
    state = np.empty(size)
    for i in range(size):
        state[i] = x[i]
    for k in range(samples.shape[0]):
        update_into(pack, lgain, scale, samples[k], state, outs[k], work)
        for i in range(size):
            state[i] = outs[k, i]


_COMPILED: dict[str, Any] = {}


def compile_kernels() -> dict[str, Any]:
    """
    Compile (or load from numba's cache) the observer update; needs numba.

    Rebinds this module's functions and the model kernel's (`flexbeam_sim.model.compiled`)
    to their compiled forms; ``update_into`` is then callable from compiled code.
    """
    if not _COMPILED:
        from numba import njit

        model_kernel.drop_stale_cache(__file__, str(model_kernel.__file__))
        model = model_kernel.compile_kernels()
        for name in ('joint_terms', 'schur', 'solve', 'solve3', 'root_loads', 'unpack'):
            globals()[name] = model[name]
        # The terms of one update inline into `update_into` (one function: its array views
        # and reference counts pruned), the exponential's loops called.
        inline = ('_column', '_frozen_terms', '_augmented', '_estimate_terms')
        for name in ('_layout', 'work_size', *inline, '_balance', '_scaling', '_dense_rows',
                     '_accumulate', '_kinematic_rows', '_exp_action', '_converged',
                     '_dense_series', 'update_into', '_update_many'):
            globals()[name] = _COMPILED[name] = njit(
                cache=True, error_model='numpy',
                inline='always' if name in inline else 'never')(globals()[name])
    return _COMPILED


class ObserverKernel:
    """
    The compiled observer update of one model and gain set (see `update_kernel`).

    ``kernel(sample, x, out)`` is one update; ``kernel.many(samples, x, outs)`` runs the rows
    of ``samples`` (K, 19) in turn in one call, row k starting from the state row k − 1 left
    in ``outs`` (K, 3(3+N)+5). ``pack``, ``lgain``, ``scale``: the constants of
    ``update_into``, the packed constants, L (row-major, zeros for ``paper``) and the
    balancing D.
    """

    def __init__(self, many: Any, pack: FloatArray, lgain: FloatArray,
                 scale: FloatArray) -> None:
        self._many = many
        self.pack, self.lgain, self.scale = pack, lgain, scale

    def __call__(self, sample: FloatArray, x: FloatArray, out: FloatArray) -> None:
        """One update: out = [x̂, θ̂̈, q̂̈, EI û''(0), EI û'''(0), F̂] from sample and x̂."""
        self._many(self.pack, self.lgain, self.scale, sample[None, :], x, out[None, :])

    def many(self, samples: FloatArray, x: FloatArray, outs: FloatArray) -> None:
        """Rows of ``samples`` in turn from x̂ into the rows of ``outs`` (C-contiguous)."""
        self._many(self.pack, self.lgain, self.scale, samples, x, outs)


def update_kernel(model: ArmBeamModel, sign: float, kp: FloatArray, kd: FloatArray,
                  gain: FloatArray | None, design_positions: FloatArray,
                  kernels: str = 'auto') -> ObserverKernel | None:
    """
    Compiled observer update ``kernel(sample, x̂, out)``, or None for the numpy path.

    The observer's model (paper kinematics; beam weight and damping allowed: the floating-frame
    and stiffening terms make g non-affine in x̂), the injection sign s of eq. 23 (+1
    corrected, −1 printed), kp [N m/rad], kd [N m s/rad], L of ``injected`` (None: ``paper``),
    θd [rad] where the fixed diagonal balancing of the exponential is computed, ``kernels``
    (`flexbeam_sim.model.compiled.use_compiled`). ``kernel(sample, x, out)``: sample = [h [s],
    θ_k, θ̇_k, τ_held, θ_k+1, θ̇_k+1, τ_estimate] (19 values; h ≤ 0: no step; the step uses the
    midpoint means) and out = [x̂ after the step (2(3+N)), θ̂̈ (3), q̂̈ (N), EI û''(0) [N m],
    EI û'''(0) [N], F̂ (3) [N m]] at the second (θ, θ̇, τ).
    """
    params = model.params
    unsupported = ('the observer model has floating-frame or stiffening terms'
                   if params.floating_frame or params.geometric_stiffening else None)
    if not model_kernel.use_compiled(kernels, unsupported, 'observer'):
        return None
    compiled = compile_kernels()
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
    compiled['_scaling'](pack, lgain, x_d, theta_d, scale)
    kernel = ObserverKernel(compiled['_update_many'], pack, lgain, scale)
    samples = np.zeros((1, 19))
    samples[:, 0] = 1e-3
    kernel.many(samples, np.zeros(size), np.empty((1, size + model.n_dof + 5)))
    return kernel

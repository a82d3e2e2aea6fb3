"""The linear design stage of the damping variant's beam gains (offline; docs/controller.md).

τ_b = −K_b [q̂; q̂̇] on the observer's modes 1 … M (``controller.damping.modes``), high-passed by
the washout. :func:`optimise_beam_gains` minimises the 1 mm settling time of |u(t,l)| in the
linearised sampled loop closed through the observer (:func:`observed_loop_map`), with joint
tracking no worse than PD + G; ``benchmarks/damping_design.py`` refines on the nonlinear loop.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
import scipy.linalg
import scipy.optimize

from flexbeam_controller.controller import Controller, lowpass_gain
from flexbeam_controller.design.poles import (
    initial_deviation,
    loop_response,
    sampled_loop_map,
    settling_time,
)
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel

FloatArray = NDArray[np.float64]


def optimise_beam_gains(model: ArmBeamModel, params: Mapping[str, Any], modes: int = 2,
                        duration: float = 6.0, max_iterations: int = 60, seed: int = 1,
                        settling_margin: float = 0.015) -> tuple[FloatArray, FloatArray]:
    """Gains on modes 1 … M of the damping term minimising the linear 1 mm settling time.

    The cost: the time |u(t,l)| of the linearised sampled scenario loop through the observer
    (:func:`observed_loop_map`) stays below 1 mm within ``duration`` [s], + 10⁻³ × its peak over
    PD + G's, + penalties (weight 10) unless ‖e‖ settles to 1 % ``settling_margin`` [s] before
    PD + G's and ends at most 0.9 × PD + G's, + the peak excess (weight 1); a sampled pole right
    of PD + G's rightmost is rejected. Searched by differential evolution (``max_iterations``,
    ``seed``, Sobol start with the zero gain; ±4000 N m/m, ±200 N m s/m on mode 1, ±3000, ±60
    above), polished by Nelder-Mead. Returns ``controller.damping.position_gains`` [N m/m] and
    ``velocity_gains`` [N m s/m], 3 M values each, mode by mode.
    """
    rate = float(params['sim.rate_hz'])
    steps = round(duration * rate)
    zmap_pd, z0 = observed_loop_map(model, params)
    tip_pd, err_pd = loop_response(model, zmap_pd, z0, steps)
    settle_pd = settling_time(err_pd, rate, 0.01 * float(err_pd[0]))
    right_pd = float(np.max(np.log(np.abs(np.linalg.eigvals(zmap_pd))))) * rate
    n = model.n_modes

    def gain(x: FloatArray) -> FloatArray:
        k = np.zeros((3, 2 * n))
        k[:, :modes] = x[:3 * modes].reshape(modes, 3).T
        k[:, n:n + modes] = x[3 * modes:].reshape(modes, 3).T
        return k

    washout = lowpass_gain(float(params['controller.damping.washout_hz']), rate)

    def cost(x: FloatArray) -> float:
        zmap, z0_b = _with_beam_gain(model, zmap_pd, z0, gain(x), washout)
        right = float(np.max(np.log(np.abs(np.linalg.eigvals(zmap))))) * rate
        if right > right_pd + 0.05:
            # Less stable than PD + G: rejected without simulating (the response may overflow).
            return 100.0 + right
        tip, err = loop_response(model, zmap, z0_b, steps)
        peak = float(np.max(tip) / np.max(tip_pd))
        penalty = 10.0 * max(0.0, settling_time(err, rate, 0.01 * float(err[0]))
                             - (settle_pd - settling_margin))
        penalty += 10.0 * max(0.0, float(err[-1] / err_pd[-1]) - 0.9)
        penalty += max(0.0, peak - 1.0)
        return settling_time(tip, rate) + 1e-3 * peak + penalty

    position = [(-4000.0, 4000.0)] * 3 + [(-3000.0, 3000.0)] * 3 * (modes - 1)
    velocity = [(-200.0, 200.0)] * 3 + [(-60.0, 60.0)] * 3 * (modes - 1)
    result = scipy.optimize.differential_evolution(
        cost, position + velocity, maxiter=max_iterations, popsize=15, seed=seed, tol=1e-8,
        polish=False, init='sobol', x0=np.zeros(6 * modes))
    polished = scipy.optimize.minimize(cost, result.x, method='Nelder-Mead',
                                       options={'maxfev': 3000, 'xatol': 1e-3, 'fatol': 1e-6})
    x: FloatArray = polished.x if polished.fun <= result.fun else result.x
    return x[:3 * modes].copy(), x[3 * modes:].copy()


def observed_loop_map(model: ArmBeamModel, params: Mapping[str, Any],
                      beam_gain: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """One-period map of the sampled loop closed through the observer, and the scenario's z(0).

    z = [δx, τ_held − G(θd), ε(, w)]: PD + G with one period of delay, the observer error
    ε = x − x̂ (eqs. 26-30), τ_b = −K_b x̂_beam of ``beam_gain`` through the washout's w.
    z(0): θ(0), beam at rest and undeformed, no torque, ε(0) = −``observer.initial_offset``.
    """
    base = dict(params)
    base['controller.variant'] = 'paper'
    pd = Controller(model, base)
    rate = float(params['sim.rate_hz'])
    theta0 = np.asarray(params['sim.initial_positions'], dtype=np.float64)
    ns = 2 * model.n_dof
    error = Observer(model, params).error_matrix(pd.theta_d)
    zmap = np.zeros((2 * ns + 3, 2 * ns + 3))
    zmap[:ns + 3, :ns + 3] = sampled_loop_map(model, pd, rate)
    zmap[ns + 3:, ns + 3:] = scipy.linalg.expm(error / rate)
    z0 = np.zeros(2 * ns + 3)
    z0[:ns + 3] = initial_deviation(model, pd, theta0, None)
    z0[ns + 3:ns + 6] = -np.asarray(params['observer.initial_offset'], dtype=np.float64)
    if beam_gain is None:
        return zmap, z0
    return _with_beam_gain(model, zmap, z0, beam_gain, pd.washout_gain)


def _with_beam_gain(model: ArmBeamModel, zmap_pd: FloatArray, z0_pd: FloatArray,
                    beam_gain: FloatArray, washout: float) -> tuple[FloatArray, FloatArray]:
    # The PD + G map through the observer with τ_b (and its washout state w) added.
    ns = 2 * model.n_dof
    size = 2 * ns + (6 if washout > 0.0 else 3)
    zmap = np.zeros((size, size))
    zmap[:2 * ns + 3, :2 * ns + 3] = zmap_pd
    z0 = np.zeros(size)
    z0[:2 * ns + 3] = z0_pd
    n, n_modes = model.n_dof, model.n_modes
    beam = np.r_[3:n, n + 3:n + 3 + n_modes]
    # τ_b,k = U z_k on the estimate x − ε.
    u = np.zeros((3, size))
    u[:, beam] = -beam_gain
    u[:, ns + 3 + beam] = beam_gain
    zmap[ns:ns + 3] += u
    if washout > 0.0:
        w = slice(2 * ns + 3, size)
        zmap[ns:ns + 3, w] -= np.eye(3)
        zmap[w] = washout * u
        zmap[w, w] += (1.0 - washout) * np.eye(3)
    return zmap, z0


def observed_loop_state(model: ArmBeamModel, theta_d: FloatArray, x: FloatArray,
                        held: FloatArray, x_hat: FloatArray, gravity_d: FloatArray,
                        washout_state: FloatArray | None = None) -> FloatArray:
    """State z of :func:`observed_loop_map` for plant x, estimate x̂, held τ, G(θd) and w [N m]."""
    parts = [x - model.state(theta_d), held - gravity_d, x - x_hat]
    if washout_state is not None:
        parts.append(washout_state)
    return np.concatenate(parts)

r"""Closed-loop poles about θd, and the beam-damping term of ``controller.variant: damping``.

Linearised closed loop. With true states, about the equilibrium (θd, q = 0, at rest) of the
weightless paper model, eq. 51 becomes τ = G(θ) − k1 (θ − θd) − k2 θ̇ [− K_b (q, q̇)]: the k3
term ‖F̂‖² k3 ė is third order (F̂ and ė both vanish there) and drops out of the linearisation
entirely, so **it cannot change any closed-loop pole**. The loop is

.. math:: \dot{δx} = (A + B K_τ) δx,

A, B from ``flexbeam_sim.model.linearise`` and K_τ = ∂τ/∂x of the controller's own law
(:meth:`Controller.law`, differentiated numerically with F̂ held at its equilibrium value,
exact because ∂(‖F̂‖² ė)/∂F̂ = 0 at ė = 0). :func:`closed_loop_poles` returns its eigenvalues.
:func:`sampled_closed_loop_poles` gives the poles of the loop as the embedded runner and the
nodes run it: ZOH at sim.rate_hz and one period of delay (``flexbeam_bringup.sil``), as rates
ln(z)/h. The delay costs phase at the high beam modes: at 1 kHz the PD's derivative action
makes modes 5-6 (≈1.3·10³ and 1.9·10³ rad/s at N = 8) grow slowly (≈ +0.3 1/s).

Beam damping. The damping variant adds τ_b = −K_b [q̂; q̂̇] with gains on the observer's
modes 1 … M (``controller.damping.modes``; :func:`design_beam_gain`), high-passed by the
washout of ``controller.damping.washout_hz`` (its state w is part of the linearised loops
here). The defaults feed back mode 1 only: higher modes carry little of the tip deflection
(their amplitudes fall like β_j⁻⁵), mode 2 did not help in the design, and modes above the
Nyquist rate (π · 1000 rad/s) alias. :func:`optimise_beam_gains` is the linear design stage
(run offline by ``benchmarks/damping_design.py``): it minimises the time after which |u(t,l)|
stays below 1 mm in the linearised sampled loop of the paper scenario closed through the
observer (:func:`observed_loop_map`), subject to joint tracking no worse than PD + G (1 %
settling time and final ‖e‖) and no sampled pole moving right of the PD's; the benchmark
then refines on the nonlinear loop continued linearly (:func:`observed_loop_state`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
import scipy.linalg
import scipy.optimize

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_sim.model import ArmBeamModel, linearise

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def design_beam_gain(model: ArmBeamModel, params: Mapping[str, Any]) -> FloatArray:
    """
    K_b of the damping term τ_b = −K_b [q̂; q̂̇]: the gains on modes 1 … M from the parameters.

    ``controller.damping.modes`` M; ``position_gains`` [N m/m] and ``velocity_gains``
    [N m s/m] hold 3 M values each, mode by mode (mode 1 on joints 1-3, then mode 2, …):
    K_b[i, j] = position_gains[3 j + i], K_b[i, N + j] = velocity_gains[3 j + i].

    Parameters
    ----------
    model : ArmBeamModel
        The design model (sets N ≥ M).
    params : Mapping[str, Any]
        ``controller.damping.modes``, ``position_gains`` and ``velocity_gains``.

    Returns
    -------
    numpy.ndarray
        K_b, shape (3, 2N).

    Raises
    ------
    flexbeam_msgs_py.errors.ParameterError
        If M exceeds N or a gain list does not hold 3 M values.
    """
    n = model.n_modes
    modes = int(params['controller.damping.modes'])
    if modes > n:
        # The design model is the observer's (observer.beam.modes, by default beam.modes).
        msg = (f'parameter controller.damping.modes: at most observer.beam.modes = {n}, '
               f'got {modes}')
        raise ParameterError(msg)
    gain = np.zeros((3, 2 * n))
    for name, offset in (('position_gains', 0), ('velocity_gains', n)):
        values = np.asarray(params[f'controller.damping.{name}'], dtype=np.float64)
        if values.shape != (3 * modes,):
            msg = (f'parameter controller.damping.{name}: {3 * modes} values for '
                   f'controller.damping.modes = {modes}, got {values.size}')
            raise ParameterError(msg)
        gain[:, offset:offset + modes] = values.reshape(modes, 3).T
    return gain


def equilibrium(model: ArmBeamModel, tau: Callable[[FloatArray], FloatArray],
                theta_d: FloatArray) -> FloatArray:
    """
    Rest state of the closed loop near θd: accelerations zero under τ(x), velocities zero.

    Weightless beam with the paper's G: exactly (θd, q = 0). With the beam's weight it is
    found by Newton's method (scipy ``fsolve``) from θd and the locked static sag; with the
    paper's G it sits away from θd (the steady error of model notes 12, item 4).

    Parameters
    ----------
    model : ArmBeamModel
        Plant model.
    tau : callable
        The control torque τ(x) [N m] with true states.
    theta_d : numpy.ndarray
        θd [rad], the starting point.

    Returns
    -------
    numpy.ndarray
        x_eq = [θ, q, 0, 0].
    """
    n = model.n_dof
    if not model.params.beam_weight:
        return model.state(theta_d)
    x0 = model.state(theta_d, model.locked_static_deflection(theta_d))

    def residual(pos: FloatArray) -> FloatArray:
        x = np.concatenate((pos, np.zeros(n)))
        ddth, ddq = model.accelerations(pos[:3], pos[3:], x[n:n + 3], x[n + 3:], tau(x))
        return np.concatenate((ddth, ddq))

    pos = scipy.optimize.fsolve(residual, x0[:n], xtol=1e-13)
    return np.concatenate((pos, np.zeros(n)))


def closed_loop_matrices(model: ArmBeamModel, controller: Any, rel_step: float = 1e-6,
                         ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """
    Linearisation of plant and control law about θd with true states.

    The law is :meth:`Controller.law` (τ_b before the washout); its beam term's own Jacobian
    K_b' = ∂τ_b/∂x is returned too, for the washout's state (``controller.damping.washout_hz``).

    Parameters
    ----------
    model : ArmBeamModel
        The plant model the loop is closed around.
    controller : Controller
        The control law (its :meth:`law`, with F̂ held at its equilibrium value).
    rel_step : float
        Relative difference step of the law's Jacobian.

    Returns
    -------
    tuple of numpy.ndarray
        A (2n × 2n), B (2n × 3) of the plant, K_τ = ∂τ/∂x and K_b' = ∂τ_b/∂x (3 × 2n each),
        n = 3 + N.
    """
    n = model.n_dof
    load_eq = (controller.static_joint_load(controller.theta_d) if model.params.beam_weight
               else np.zeros(3))

    def tau(x: FloatArray) -> FloatArray:
        result: FloatArray = controller.law(x[:3], x[n:n + 3], x[3:n], x[n + 3:], load_eq)
        return result

    x_eq = equilibrium(model, tau, controller.theta_d)
    tau_eq = tau(x_eq)
    a, b = linearise(model, x_eq, tau_eq)
    def beam(x: FloatArray) -> FloatArray:
        result: FloatArray = controller.beam_torque(x[:3], x[3:n], x[n + 3:])
        return result

    k = np.empty((3, x_eq.size))
    k_beam = np.empty((3, x_eq.size))
    for i in range(x_eq.size):
        step = rel_step * max(1.0, abs(x_eq[i]))
        dx = np.zeros(x_eq.size)
        dx[i] = step
        k[:, i] = (tau(x_eq + dx) - tau(x_eq - dx)) / (2.0 * step)
        k_beam[:, i] = (beam(x_eq + dx) - beam(x_eq - dx)) / (2.0 * step)
    return a, b, k, k_beam


def _washes_out(controller: Any) -> bool:
    # The washout adds a state only where there is a beam term to filter.
    return controller.beam_gain is not None and controller.washout_gain > 0.0


def closed_loop_poles(model: ArmBeamModel, controller: Any) -> ComplexArray:
    """
    Poles of the linearised continuous closed loop about θd (true states; module docstring).

    Parameters
    ----------
    model : ArmBeamModel
        Plant model.
    controller : Controller
        Control law (k1, k2 and, for the damping variant, K_b; k3 drops out).

    Returns
    -------
    numpy.ndarray
        Eigenvalues of A + B K_τ [1/s], slowest (largest real part) first; with the washout
        (state w, ẇ = ω_w (K_b' x − w), τ = K_τ x − w) those of the loop augmented by w.
    """
    a, b, k, k_beam = closed_loop_matrices(model, controller)
    loop = a + b @ k
    if _washes_out(controller):
        rate = controller.washout_rate
        loop = np.block([[loop, -b], [rate * k_beam, -rate * np.eye(3)]])
    poles = np.linalg.eigvals(loop).astype(np.complex128)
    return _sorted(poles)


def sampled_closed_loop_poles(model: ArmBeamModel, controller: Any,
                              rate_hz: float) -> ComplexArray:
    """
    Poles of the loop as the runner closes it: ZOH at ``rate_hz``, one period of delay.

    The state z_k = [δx_k; τ_held,k] evolves as δx_{k+1} = A_d δx_k + B_d τ_held,k,
    τ_held,k+1 = K_τ δx_k (the command computed at t_k is held from t_{k+1}); with the washout
    z_k ends with its state w_k: τ_held,k+1 = K_τ δx_k − w_k, w_{k+1} = a w_k + (1 − a) K_b' δx_k.
    The eigenvalues z of that map are returned as equivalent continuous rates ln(z)/h.

    Parameters
    ----------
    model : ArmBeamModel
        Plant model.
    controller : Controller
        Control law.
    rate_hz : float
        sim.rate_hz [Hz].

    Returns
    -------
    numpy.ndarray
        ln(z)·rate_hz [1/s], slowest (largest real part) first; the imaginary parts of modes
        above the Nyquist rate π·rate_hz alias.
    """
    zmap = sampled_loop_map(model, controller, rate_hz)
    z: ComplexArray = np.linalg.eigvals(zmap).astype(np.complex128)
    rates: ComplexArray = np.log(z).astype(np.complex128) * rate_hz
    return _sorted(rates)


def sampled_loop_map(model: ArmBeamModel, controller: Any, rate_hz: float) -> FloatArray:
    """
    One-period map of [δx; τ_held] (and the washout's w) of the sampled, delayed loop.

    See :func:`sampled_closed_loop_poles`.

    Returns
    -------
    numpy.ndarray
        Shape (2n + 3, 2n + 3), n = 3 + N; (2n + 6, 2n + 6) with the washout.
    """
    a, b, k, k_beam = closed_loop_matrices(model, controller)
    ns = a.shape[0]
    h = 1.0 / rate_hz
    block = np.zeros((ns + 3, ns + 3))
    block[:ns, :ns] = a * h
    block[:ns, ns:] = b * h
    # ZOH discretisation: exp([[A, B], [0, 0]] h) = [[A_d, B_d], [0, I]].
    expo = scipy.linalg.expm(block)
    washes = _washes_out(controller)
    size = ns + (6 if washes else 3)
    zmap = np.zeros((size, size))
    zmap[:ns, :ns] = expo[:ns, :ns]
    zmap[:ns, ns:ns + 3] = expo[:ns, ns:]
    zmap[ns:ns + 3, :ns] = k
    if washes:
        gain = controller.washout_gain
        zmap[ns:ns + 3, ns + 3:] = -np.eye(3)
        zmap[ns + 3:, :ns] = gain * k_beam
        zmap[ns + 3:, ns + 3:] = (1.0 - gain) * np.eye(3)
    return zmap


def _sorted(poles: ComplexArray) -> ComplexArray:
    order = np.lexsort((np.abs(poles.imag), -poles.real))
    result: ComplexArray = poles[order]
    return result


def linear_response(model: ArmBeamModel, controller: Any, rate_hz: float, theta0: FloatArray,
                    duration: float, tau0: FloatArray | None = None,
                    ) -> tuple[FloatArray, FloatArray]:
    """
    Tip deflection and joint error of the linearised sampled loop from a joint offset.

    Parameters
    ----------
    model : ArmBeamModel
        Plant model.
    controller : Controller
        Control law.
    rate_hz : float
        sim.rate_hz [Hz].
    theta0 : numpy.ndarray
        θ(0) [rad] (the beam at rest, undeformed).
    duration : float
        Simulated time [s].
    tau0 : numpy.ndarray, optional
        Torque held over the first period [N m] (default zero, ``sim.no_command_torque``).

    Returns
    -------
    tuple of numpy.ndarray
        |u(t_k, l)| [m] and ‖θ(t_k) − θd‖ [rad] at t_k = k / rate_hz, k = 0 … K − 1.
    """
    zmap = sampled_loop_map(model, controller, rate_hz)
    z0 = np.zeros(zmap.shape[0])
    z0[:2 * model.n_dof + 3] = _initial_deviation(model, controller, theta0, tau0)
    return _response(model, zmap, z0, round(duration * rate_hz))


def _initial_deviation(model: ArmBeamModel, controller: Any, theta0: FloatArray,
                       tau0: FloatArray | None) -> FloatArray:
    # [δx; τ_held − G(θd)] of a start at θ(0), the beam at rest and undeformed.
    ns = 2 * model.n_dof
    z = np.zeros(ns + 3)
    z[:3] = np.asarray(theta0, dtype=np.float64) - controller.theta_d
    z[ns:] = (np.zeros(3) if tau0 is None else tau0) - controller.gravity_torque(
        controller.theta_d)
    return z


def _response(model: ArmBeamModel, zmap: FloatArray, z0: FloatArray,
              steps: int) -> tuple[FloatArray, FloatArray]:
    # z_k = V Λ^k V⁻¹ z_0: every sample at once from the eigen-decomposition of the map.
    n = model.n_dof
    tip_row = np.zeros(z0.size)
    tip_row[3:n] = model.modes.shape(1.0)[0]
    lam, vec = np.linalg.eig(zmap)
    coeff = np.linalg.solve(vec, z0.astype(np.complex128))
    # λ^k by a running product: 10× cheaper than complex powers, error ~k·eps (1e-12 here).
    powers = np.empty((lam.size, steps), dtype=np.complex128)
    powers[:, :1] = 1.0
    powers[:, 1:] = lam[:, None]
    np.cumprod(powers, axis=1, out=powers)
    rows = np.vstack((tip_row, np.eye(z0.size)[:3])) @ vec
    out = ((rows * coeff[None, :]) @ powers).real
    tip: FloatArray = np.abs(out[0])
    err: FloatArray = np.linalg.norm(out[1:], axis=0)
    return tip, err


def settling_time(tip: FloatArray, rate_hz: float, threshold: float = 1e-3) -> float:
    """
    Time from which |u(t, l)| stays below ``threshold`` [s] (0 if it never reaches it).

    Parameters
    ----------
    tip : numpy.ndarray
        |u(t_k, l)| [m] at t_k = k / rate_hz.
    rate_hz : float
        Sampling rate [Hz].
    threshold : float
        [m], 1 mm by default (issue 4).
    """
    above = np.nonzero(tip >= threshold)[0]
    return 0.0 if above.size == 0 else float(above[-1] + 1) / rate_hz


def optimise_beam_gains(model: ArmBeamModel, params: Mapping[str, Any], modes: int = 2,
                        duration: float = 6.0, max_iterations: int = 60, seed: int = 1,
                        settling_margin: float = 0.015) -> tuple[FloatArray, FloatArray]:
    """
    Gains on modes 1 … M of the damping term minimising the linear 1 mm settling time.

    The cost is the time after which |u(t,l)| of the linearised sampled loop of the scenario
    (θ(0) = ``sim.initial_positions``, the beam at rest), closed through the observer's
    estimate (its linear error system from ``observer.initial_offset``), stays below 1 mm,
    plus 10⁻³ × its peak over PD + G's. Tracking-aware penalties (10 per unit of excess):
    the time from which ‖e‖ stays below 1 % of ‖e(0)‖ must be ``settling_margin`` earlier
    than PD + G's, ‖e‖ at the end of the horizon at most 0.9 × PD + G's, the peak |u(t,l)|
    no larger (weight 1). Candidates with a sampled pole right of the rightmost sampled pole
    of PD + G (the delay-limited high modes) are rejected. Searched by scipy's differential
    evolution (seeded, Sobol start including the zero gain), within ±4000 N m/m and
    ±200 N m s/m on mode 1 and ±3000 N m/m, ±60 N m s/m on higher modes, then polished by
    Nelder-Mead.

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    params : Mapping[str, Any]
        Parameters (gains, θd, θ(0), sim.rate_hz, observer gains).
    modes : int
        M, the number of modes fed back.
    duration : float
        Horizon of the linear response [s] (beyond PD + G's 1 % settling, 3.65 s).
    max_iterations : int
        Generations of the differential evolution.
    seed : int
        Its seed.
    settling_margin : float
        Required lead of the 1 % settling of ‖e‖ over PD + G's [s] (the nonlinear loop's
        differs from the linear one by a few ms).

    Returns
    -------
    tuple of numpy.ndarray
        ``controller.damping.position_gains`` [N m/m] and ``velocity_gains`` [N m s/m],
        3 M values each, mode by mode.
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

    from flexbeam_controller.controller import Controller

    washout = Controller(model, params).washout_gain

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
    """
    One-period map of the sampled loop closed through the observer, and the scenario's z(0).

    State z = [δx, τ_held − G(θd), ε], ε = x − x̂ the observer error: PD + G (k3 = 0 at the
    linearisation) plus one period of delay, and the observer's own linear error system
    ε̇ = A_ε ε (same model, eqs. 26-30), which evolves whatever the torque. The damping term
    acts on the estimate, τ_b = −K_b x̂_beam = −K_b x_beam + K_b ε_beam; with
    ``controller.damping.washout_hz`` > 0 it passes the washout, whose state w ends z
    (τ_held,k+1 ∋ τ_b,k − w_k, w_{k+1} = a w_k + (1 − a) τ_b,k).

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    params : Mapping[str, Any]
        Parameters (θd, θ(0) = ``sim.initial_positions``, sim.rate_hz, observer gains,
        ``observer.initial_offset``).
    beam_gain : numpy.ndarray, optional
        K_b, shape (3, 2N) (:func:`design_beam_gain`); None for PD + G.

    Returns
    -------
    tuple of numpy.ndarray
        The map, shape (2 ns + 3,)², ns = 2 (3 + N) (+ 3 with the washout), and z(0) of the
        scenario (θ(0), the beam at rest and undeformed, zero torque held,
        ε(0) = −``observer.initial_offset``, w = 0).
    """
    from flexbeam_controller.controller import Controller
    from flexbeam_observer.observer import Observer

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
    z0[:ns + 3] = _initial_deviation(model, pd, theta0, None)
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
    """
    State z of :func:`observed_loop_map` for a loop at plant state x with estimate x̂.

    Lets a nonlinear run be continued linearly once it is near θd.

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    theta_d : numpy.ndarray
        θd [rad], shape (3,).
    x, x_hat : numpy.ndarray
        Plant state and the observer's estimate [θ, q, θ̇, q̇], shape (2(3+N),).
    held : numpy.ndarray
        Torque held over the next period [N m], shape (3,).
    gravity_d : numpy.ndarray
        The controller's gravity torque at θd [N m], shape (3,).
    washout_state : numpy.ndarray, optional
        The washout's w [N m] (``Controller.washout_state``), for a map with the washout.

    Returns
    -------
    numpy.ndarray
        z, shape (4(3+N) + 3,) (+ 3 with ``washout_state``).
    """
    parts = [x - model.state(theta_d), held - gravity_d, x - x_hat]
    if washout_state is not None:
        parts.append(washout_state)
    return np.concatenate(parts)


def loop_response(model: ArmBeamModel, zmap: FloatArray, z0: FloatArray,
                  steps: int) -> tuple[FloatArray, FloatArray]:
    """
    |u(t_k, l)| [m] and ‖θ(t_k) − θd‖ [rad] of z_{k+1} = Φ z_k, k = 0 … steps − 1.

    Parameters
    ----------
    model : ArmBeamModel
        The model (tip row).
    zmap : numpy.ndarray
        Φ, whose first 2(3+N) state entries are δx.
    z0 : numpy.ndarray
        z_0.
    steps : int
        Number of samples.

    Returns
    -------
    tuple of numpy.ndarray
        Shape (steps,) each.
    """
    return _response(model, zmap, z0, steps)


def observed_linear_response(model: ArmBeamModel, params: Mapping[str, Any],
                             beam_gain: FloatArray | None,
                             duration: float) -> tuple[FloatArray, FloatArray]:
    """
    Tip deflection and joint error of the linearised sampled loop closed through the observer.

    The loop of :func:`optimise_beam_gains` (:func:`observed_loop_map`) from the scenario's
    start.

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    params : Mapping[str, Any]
        Parameters (gains, θd, θ(0), sim.rate_hz, observer gains).
    beam_gain : numpy.ndarray or None
        K_b, shape (3, 2N); None for PD + G.
    duration : float
        Simulated time [s].

    Returns
    -------
    tuple of numpy.ndarray
        |u(t_k, l)| [m] and ‖θ(t_k) − θd‖ [rad] at t_k = k / sim.rate_hz.
    """
    zmap, z0 = observed_loop_map(model, params, beam_gain)
    return _response(model, zmap, z0, round(duration * float(params['sim.rate_hz'])))

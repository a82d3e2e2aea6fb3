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
makes modes 6-7 (≈1.3·10³ and 1.9·10³ rad/s at N = 8) grow slowly (≈ +0.3 1/s).

Beam damping. The damping variant adds τ_b = −K_b [q̂; q̂̇] with gains on the observer's first
mode only, K_b[:, 0] = ``controller.damping.position_gains`` [N m/m] and
K_b[:, N] = ``controller.damping.velocity_gains`` [N m s/m]. Feeding back higher modes is
useless and risky: their amplitudes fall like β_j⁻⁵ and those above the Nyquist rate
(π · 1000 rad/s) alias. The default gains come from :func:`optimise_beam_gains` (run offline by
``benchmarks/damping_design.py``, then refined there on the nonlinear loop): it minimises the
time after which |u(t,l)| stays below 1 mm in the linearised sampled loop of the paper
scenario closed through the observer, subject to joint tracking no worse than PD + G
(integral and final ‖e‖) and no sampled pole moving right of the PD's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
import scipy.linalg
import scipy.optimize

from flexbeam_sim.model import ArmBeamModel, linearise

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def design_beam_gain(model: ArmBeamModel, params: Mapping[str, Any]) -> FloatArray:
    """
    K_b of the damping term τ_b = −K_b [q̂; q̂̇]: the first-mode gains from the parameters.

    Parameters
    ----------
    model : ArmBeamModel
        The design model (sets N).
    params : Mapping[str, Any]
        ``controller.damping.position_gains`` [N m/m] and ``velocity_gains`` [N m s/m].

    Returns
    -------
    numpy.ndarray
        K_b, shape (3, 2N).
    """
    n = model.n_modes
    gain = np.zeros((3, 2 * n))
    gain[:, 0] = np.asarray(params['controller.damping.position_gains'], dtype=np.float64)
    gain[:, n] = np.asarray(params['controller.damping.velocity_gains'], dtype=np.float64)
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


def closed_loop_matrices(model: ArmBeamModel, controller: Any,
                         rel_step: float = 1e-6) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Linearisation of plant and control law about θd with true states.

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
        A (2n × 2n), B (2n × 3) of the plant and K_τ = ∂τ/∂x (3 × 2n), n = 3 + N.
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
    k = np.empty((3, x_eq.size))
    for i in range(x_eq.size):
        step = rel_step * max(1.0, abs(x_eq[i]))
        dx = np.zeros(x_eq.size)
        dx[i] = step
        k[:, i] = (tau(x_eq + dx) - tau(x_eq - dx)) / (2.0 * step)
    return a, b, k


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
        Eigenvalues of A + B K_τ [1/s], slowest (largest real part) first.
    """
    a, b, k = closed_loop_matrices(model, controller)
    poles = np.linalg.eigvals(a + b @ k).astype(np.complex128)
    return _sorted(poles)


def sampled_closed_loop_poles(model: ArmBeamModel, controller: Any,
                              rate_hz: float) -> ComplexArray:
    """
    Poles of the loop as the runner closes it: ZOH at ``rate_hz``, one period of delay.

    The state z_k = [δx_k; τ_held,k] evolves as δx_{k+1} = A_d δx_k + B_d τ_held,k,
    τ_held,k+1 = K_τ δx_k (the command computed at t_k is held from t_{k+1}); the eigenvalues
    z of that map are returned as equivalent continuous rates ln(z)/h.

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
    One-period map of [δx; τ_held] of the sampled, delayed loop.

    See :func:`sampled_closed_loop_poles`.

    Returns
    -------
    numpy.ndarray
        Shape (2n + 3, 2n + 3), n = 3 + N.
    """
    a, b, k = closed_loop_matrices(model, controller)
    ns = a.shape[0]
    h = 1.0 / rate_hz
    block = np.zeros((ns + 3, ns + 3))
    block[:ns, :ns] = a * h
    block[:ns, ns:] = b * h
    # ZOH discretisation: exp([[A, B], [0, 0]] h) = [[A_d, B_d], [0, I]].
    expo = scipy.linalg.expm(block)
    zmap = np.zeros((ns + 3, ns + 3))
    zmap[:ns, :ns] = expo[:ns, :ns]
    zmap[:ns, ns:] = expo[:ns, ns:]
    zmap[ns:, :ns] = k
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
    z0 = _initial_deviation(model, controller, theta0, tau0)
    return _response(model, zmap, z0, round(duration * rate_hz))


def _initial_deviation(model: ArmBeamModel, controller: Any, theta0: FloatArray,
                       tau0: FloatArray | None) -> FloatArray:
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
    powers = lam[:, None] ** np.arange(steps)[None, :]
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


def optimise_beam_gains(model: ArmBeamModel, params: Mapping[str, Any],
                        duration: float = 3.0, max_iterations: int = 60,
                        seed: int = 1) -> tuple[FloatArray, FloatArray]:
    """
    First-mode gains of the damping term minimising the linear 1 mm settling time.

    The cost is the time after which |u(t,l)| of the linearised sampled loop of the scenario
    (θ(0) = ``sim.initial_positions``, the beam at rest), closed through the observer's
    estimate (its linear error system from ``observer.initial_offset``), stays below 1 mm,
    plus a small
    multiple of ∫u(t,l)² dt to break ties. Penalties enforce ∫‖e‖ dt, ‖e‖ at the end and the
    peak |u(t,l)| no larger than with PD + G alone (joint tracking no worse); candidates
    with a sampled pole right of the rightmost sampled pole of PD + G (the delay-limited
    high modes) are rejected.
    Searched by scipy's differential evolution (seeded, so reproducible) within ±3000 N m/m
    and ±60 N m s/m.

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    params : Mapping[str, Any]
        Parameters (gains, θd, θ(0), sim.rate_hz).
    duration : float
        Horizon of the linear response [s].
    max_iterations : int
        Generations of the differential evolution.
    seed : int
        Its seed.

    Returns
    -------
    tuple of numpy.ndarray
        Position gains [N m/m] and velocity gains [N m s/m] of mode 1, shape (3,) each.
    """
    import scipy.optimize

    rate = float(params['sim.rate_hz'])
    steps = round(duration * rate)
    zmap_pd, z0 = _observed_loop(model, params)
    tip_pd, err_pd = _response(model, zmap_pd, z0, steps)
    right_pd = float(np.max(np.log(np.abs(np.linalg.eigvals(zmap_pd))))) * rate

    def cost(gains: FloatArray) -> float:
        zmap = _with_beam_gains(model, zmap_pd, gains)
        right = float(np.max(np.log(np.abs(np.linalg.eigvals(zmap))))) * rate
        if right > right_pd + 0.05:
            # Less stable than PD + G: rejected without simulating (the response may overflow).
            return 100.0 + right
        tip, err = _response(model, zmap, z0, steps)
        penalty = 10.0 * max(0.0, float(np.sum(err) / np.sum(err_pd)) - 1.0)
        penalty += 10.0 * max(0.0, float(err[-1] / err_pd[-1]) - 1.0)
        penalty += 10.0 * max(0.0, float(np.max(tip) / np.max(tip_pd)) - 1.0)
        ties = 1e-3 * float(np.sum(tip**2) / np.sum(tip_pd**2))
        return settling_time(tip, rate) + ties + penalty

    bounds = [(-3000.0, 3000.0)] * 3 + [(-60.0, 60.0)] * 3
    result = scipy.optimize.differential_evolution(cost, bounds, maxiter=max_iterations,
                                                   popsize=12, seed=seed, tol=1e-7,
                                                   polish=True)
    gains: FloatArray = result.x
    return gains[:3].copy(), gains[3:].copy()


def _observed_loop(model: ArmBeamModel,
                   params: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
    # The sampled map of PD + G closed through the observer's estimate, state
    # z = [x, τ held, ε], and z(0) of the scenario.
    import scipy.linalg

    from flexbeam_controller.controller import Controller
    from flexbeam_observer.observer import Observer

    base = dict(params)
    base['controller.variant'] = 'paper'
    pd = Controller(model, base)
    rate = float(params['sim.rate_hz'])
    theta0 = np.asarray(params['sim.initial_positions'], dtype=np.float64)
    ns = 2 * model.n_dof
    # The loop acts on the estimate x̂ = x − ε; the observer error ε obeys ε̇ = A_ε ε
    # whatever the torque (same model, eqs. 26-30), from ε(0) = −observer.initial_offset.
    error = Observer(model, params).error_matrix(pd.theta_d)
    zmap = np.zeros((2 * ns + 3, 2 * ns + 3))
    zmap[:ns + 3, :ns + 3] = sampled_loop_map(model, pd, rate)
    zmap[ns + 3:, ns + 3:] = scipy.linalg.expm(error / rate)
    z0 = np.concatenate((_initial_deviation(model, pd, theta0, None), np.zeros(ns)))
    z0[ns + 3:ns + 6] = -np.asarray(params['observer.initial_offset'], dtype=np.float64)
    return zmap, z0


def _with_beam_gains(model: ArmBeamModel, zmap_pd: FloatArray, gains: FloatArray) -> FloatArray:
    # τ_b = −K_b [q̂1; q̂̇1] = −K_b [q1; q̇1] + K_b [ε_q1; ε_q̇1]: only the rows of the
    # held torque change.
    ns = 2 * model.n_dof
    q1, dq1 = 3, model.n_dof + 3
    zmap = zmap_pd.copy()
    rows = slice(ns, ns + 3)
    zmap[rows, q1] -= gains[:3]
    zmap[rows, dq1] -= gains[3:]
    zmap[rows, ns + 3 + q1] += gains[:3]
    zmap[rows, ns + 3 + dq1] += gains[3:]
    return zmap


def observed_linear_response(model: ArmBeamModel, params: Mapping[str, Any],
                             gains: FloatArray | None,
                             duration: float) -> tuple[FloatArray, FloatArray]:
    """
    Tip deflection and joint error of the linearised sampled loop closed through the observer.

    The loop of :func:`optimise_beam_gains`: plant + one period of delay + the observer's
    linear error system from ``observer.initial_offset``, from θ(0) = ``sim.initial_positions``.

    Parameters
    ----------
    model : ArmBeamModel
        The design model.
    params : Mapping[str, Any]
        Parameters (gains, θd, θ(0), sim.rate_hz, observer gains).
    gains : numpy.ndarray or None
        First-mode position [N m/m] and velocity [N m s/m] gains, shape (6,); None for PD + G.
    duration : float
        Simulated time [s].

    Returns
    -------
    tuple of numpy.ndarray
        |u(t_k, l)| [m] and ‖θ(t_k) − θd‖ [rad] at t_k = k / sim.rate_hz.
    """
    zmap, z0 = _observed_loop(model, params)
    if gains is not None:
        zmap = _with_beam_gains(model, zmap, np.asarray(gains, dtype=np.float64))
    return _response(model, zmap, z0, round(duration * float(params['sim.rate_hz'])))

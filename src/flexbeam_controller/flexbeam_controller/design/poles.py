r"""Poles and linear responses of the closed loop about θd (offline analysis).

About the rest state at θd, eq. 51's k3 term ‖F̂‖² k3 ė is third order and drops out: it cannot
change a closed-loop pole. :func:`closed_loop_poles` gives the eigenvalues of A + B K_τ (A, B of
``flexbeam_sim.model.linearise``, K_τ = ∂τ/∂x of :meth:`Controller.law`);
:func:`sampled_closed_loop_poles` those of the loop ZOH at sim.rate_hz with one period of delay
as ``flexbeam sil`` runs it, as rates ln(z)/h (the damping variant's washout adds its state w).
docs/controller.md, "Linearised closed loop and its poles", has the derivation and results.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
import scipy.linalg
import scipy.optimize

from flexbeam_controller.controller import Controller
from flexbeam_sim.model import ArmBeamModel, linearise

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def equilibrium(model: ArmBeamModel, tau: Callable[[FloatArray], FloatArray],
                theta_d: FloatArray) -> FloatArray:
    """Rest state [θ, q, 0, 0] of the loop τ(x) near θd: (θd, 0), or by ``fsolve`` with weight."""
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


def closed_loop_matrices(model: ArmBeamModel, controller: Controller, rel_step: float = 1e-6,
                         ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Return A, B, K_τ = ∂τ/∂x (F̂ at equilibrium) and K_b' = ∂τ_b/∂x about θd, true states."""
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


def _washes_out(controller: Controller) -> bool:
    # The washout adds a state only where there is a beam term to filter.
    return controller.beam_gain is not None and controller.washout_gain > 0.0


def closed_loop_poles(model: ArmBeamModel, controller: Controller) -> ComplexArray:
    """Poles [1/s] of A + B K_τ (with the washout's state w if any), slowest first."""
    a, b, k, k_beam = closed_loop_matrices(model, controller)
    loop = a + b @ k
    if _washes_out(controller):
        rate = controller.washout_rate
        loop = np.block([[loop, -b], [rate * k_beam, -rate * np.eye(3)]])
    poles = np.linalg.eigvals(loop).astype(np.complex128)
    return _sorted(poles)


def sampled_closed_loop_poles(model: ArmBeamModel, controller: Controller,
                              rate_hz: float) -> ComplexArray:
    """Poles ln(z)·rate_hz [1/s] of the loop ZOH at ``rate_hz`` with one period of delay.

    z_k = [δx_k; τ_held,k (; w_k)]: δx_{k+1} = A_d δx_k + B_d τ_held,k, τ_held,k+1 = K_τ δx_k
    (− w_k), w_{k+1} = a w_k + (1 − a) K_b' δx_k. Slowest first; modes above π·rate_hz alias.
    """
    zmap = sampled_loop_map(model, controller, rate_hz)
    z: ComplexArray = np.linalg.eigvals(zmap).astype(np.complex128)
    rates: ComplexArray = np.log(z).astype(np.complex128) * rate_hz
    return _sorted(rates)


def sampled_loop_map(model: ArmBeamModel, controller: Controller, rate_hz: float) -> FloatArray:
    """One-period map of [δx; τ_held] (and w) of :func:`sampled_closed_loop_poles`."""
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


def initial_deviation(model: ArmBeamModel, controller: Controller, theta0: FloatArray,
                      tau0: FloatArray | None) -> FloatArray:
    """Return [δx; τ_held − G(θd)] at θ(0) [rad], beam at rest, ``tau0`` [N m] held (None: 0)."""
    ns = 2 * model.n_dof
    z = np.zeros(ns + 3)
    z[:3] = np.asarray(theta0, dtype=np.float64) - controller.theta_d
    z[ns:] = (np.zeros(3) if tau0 is None else tau0) - controller.gravity_torque(
        controller.theta_d)
    return z


def loop_response(model: ArmBeamModel, zmap: FloatArray, z0: FloatArray,
                  steps: int) -> tuple[FloatArray, FloatArray]:
    """Return |u(t_k, l)| [m] and ‖θ(t_k) − θd‖ [rad] of z_{k+1} = ``zmap`` z_k from ``z0``."""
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
    """Return when |u(t_k, l)|, t_k = k/``rate_hz``, stays below ``threshold`` [m] (0: never)."""
    above = np.nonzero(tip >= threshold)[0]
    return 0.0 if above.size == 0 else float(above[-1] + 1) / rate_hz

r"""Optional compiled (numba) form of `Controller.torque`, for the compiled closed loop.

`flexbeam_controller.controller.Controller` is the reference (the nodes use it); this module
evaluates the same law in compiled scalar code so that `flexbeam_bringup.compiled_loop` can run
measurement → observer → controller → plant without a Python call per period:

.. math::

    τ = \mathrm{clamp}\big(G(θ) − k_1 e − k_2 \dot e + τ_{b,hp} − k_3 \dot e\, g(\bar F)\big),
    \qquad e = θ − θ_d,\; \dot e = \dot θ

(eq. 51; g = ‖F̄‖² for ``k3_form: norm``, F̄ ∘ F̄ for ``componentwise``), with F̄ the k3
filter's low-passed F̂ (``controller.k3_filter_hz`` > 0, F̄_k = F̄_{k−1} + (1 − e^{−2π f_c T})
(F̂_k − F̄_{k−1}), started at the first F̂ and again when the estimate's time jumps back) and
τ_b,hp the washed-out damping term −K_b [q̂; q̂̇] of ``controller.variant: damping``. The stale
estimate watchdog (PD + G alone), the non-finite fallbacks (PD + G, then zero torque) and the
saturation count are those of `Controller.torque`, in the same order.

Supported configurations (`supports`): ``controller.gravity: paper`` (G(θ) of A19-A21 by the
model kernel's `flexbeam_sim.model.compiled.gravity`), the k3 filter on, and for the damping
variant a weightless design model (no static sag to subtract). ``matched`` gravity is not
supported: even on a weightless design model it adds G_beam(θ), the undeformed beam's weight
(``Controller.gravity_torque``), so it does not equal ``paper``. The law equals
`Controller.torque` to 1e-12 (tests/controller/test_compiled_law.py).

Layouts. ``law`` (`law_constants`): θd (3), k1 (3), k2 (3), k3 (3), −τ_max (3), τ_max (3),
1 − e^{−2π f_c T}, timeout [s], componentwise flag, washout 1 − e^{−2π f_w T}, g [m/s²], μ1 (3),
damping flag. ``state`` (`law_state`): F̄ (3), F̄ set flag, time of F̄ [s], washout w (3), w time
set flag, time of w [s], saturation count, non-finite count.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_controller.controller import Controller
from flexbeam_sim.model import compiled

FloatArray = NDArray[np.float64]

_STATE_SIZE = 12


def supports(controller: Controller) -> bool:
    """Whether `torque` covers the controller's configuration (module docstring)."""
    weightless = not controller.model.params.beam_weight
    return (controller.gravity == 'paper' and controller.k3_filter_gain > 0.0
            and (controller.beam_gain is None or weightless))


def law_constants(controller: Controller) -> tuple[FloatArray, FloatArray]:
    """Return a supported controller's constants ``law`` and K_b (3, 2N; zeros for ``paper``)."""
    g, mu1 = controller.model.g, controller.model.kernel_constants().mu1
    law = np.concatenate((controller.theta_d, controller.k1, controller.k2, controller.k3,
                          controller._lower, controller.limits,
                          [controller.k3_filter_gain, controller.timeout,
                           1.0 if controller.k3_form == 'componentwise' else 0.0,
                           controller.washout_gain, g], mu1,
                          [0.0 if controller.beam_gain is None else 1.0]))
    gain = (np.zeros((3, 2 * controller.model.n_modes)) if controller.beam_gain is None
            else controller.beam_gain)
    return np.ascontiguousarray(law, dtype=np.float64), np.ascontiguousarray(gain,
                                                                             dtype=np.float64)


def law_state(controller: Controller) -> FloatArray:
    """Return the controller's running state in the ``state`` layout (module docstring)."""
    state = np.zeros(_STATE_SIZE)
    if controller._filtered_load is not None:
        state[0:3] = controller._filtered_load
        state[3] = 1.0
    if controller._filtered_time is not None:
        state[4] = controller._filtered_time
    state[5:8] = controller._washout_state
    if controller._washout_time is not None:
        state[8], state[9] = 1.0, controller._washout_time
    state[10], state[11] = controller.saturation_count, controller.nonfinite_count
    return state


def store_law_state(controller: Controller, state: FloatArray) -> None:
    """Write a ``state`` (module docstring) back into the controller (its Python path)."""
    if state[3] != 0.0:
        controller._filtered_load = state[0:3].copy()
        controller._filtered_time = float(state[4])
    controller._washout_state = state[5:8].copy()
    if state[8] != 0.0:
        controller._washout_time = float(state[9])
    controller.saturation_count = int(state[10])
    controller.nonfinite_count = int(state[11])


def _finite3_scalar(v: Any) -> bool:
    return bool(np.isfinite(v[0]) and np.isfinite(v[1]) and np.isfinite(v[2]))


def _pd_gravity_scalar(law: Any, theta: Any, dtheta: Any, out: Any) -> None:
    # G(θ) − k1 (θ − θd) − k2 θ̇ (Controller._pd_gravity).
    t1, t2, t3 = theta[0], theta[1], theta[2]
    g1, g2, g3 = _gravity(law[22], law[23:26], np.cos(t1), np.cos(t1 + t2),
                          np.cos(t1 + t2 + t3))
    out[0], out[1], out[2] = g1, g2, g3
    for i in range(3):
        out[i] = out[i] - law[3 + i] * (theta[i] - law[i]) - law[6 + i] * dtheta[i]


def _torque(law: Any, gain: Any, state: Any, theta: Any, dtheta: Any, q: Any, dq: Any,
            joint_load: Any, estimate_t: float, t: float, out: Any) -> None:
    # Controller.torque with the k3 filter on (gravity paper), its state in ``state``; the
    # clamped τ [N m] into out.
    tau = np.empty(3)
    if not _finite3(theta):
        state[11] += 1.0
        tau[:] = 0.0
    elif t - estimate_t > law[19]:
        _pd_gravity_into(law, theta, dtheta, tau)
    else:
        # filter_load: a non-finite F̂ passes unfiltered and leaves the filter alone.
        load = np.empty(3)
        if not _finite3(joint_load):
            load[:] = joint_load
        else:
            restarted = state[3] != 0.0 and estimate_t < state[4]
            state[4] = estimate_t
            if state[3] == 0.0 or restarted:
                state[0:3] = joint_load
                state[3] = 1.0
            else:
                for i in range(3):
                    state[i] = state[i] + law[18] * (joint_load[i] - state[i])
            load[:] = state[0:3]
        # _washed_beam_torque: τ_b = −K_b [q̂; q̂̇], then the washout (if on, and τ_b finite).
        beam = np.zeros(3)
        if law[26] != 0.0:
            nm = q.shape[0]
            v = np.empty(2 * nm)
            v[:nm] = q
            v[nm:] = dq
            product = np.dot(gain, v)
            for i in range(3):
                beam[i] = -product[i]
            if law[21] != 0.0 and _finite3(beam):
                if state[8] != 0.0 and estimate_t < state[9]:
                    state[5:8] = 0.0
                state[8], state[9] = 1.0, estimate_t
                for i in range(3):
                    raw = beam[i]
                    beam[i] = raw - state[5 + i]
                    state[5 + i] = state[5 + i] + law[21] * (raw - state[5 + i])
        # _law_dynamic: G − k1 e − k2 ė + τ_b − k3 ė g(F̄).
        t1, t2, t3 = theta[0], theta[1], theta[2]
        g1, g2, g3 = _gravity(law[22], law[23:26], np.cos(t1), np.cos(t1 + t2),
                              np.cos(t1 + t2 + t3))
        tau[0], tau[1], tau[2] = g1, g2, g3
        for i in range(3):
            tau[i] = tau[i] - law[3 + i] * (theta[i] - law[i]) - law[6 + i] * dtheta[i] + beam[i]
        if law[20] == 0.0:
            square = np.dot(load, load)
            for i in range(3):
                tau[i] = tau[i] - square * (law[9 + i] * dtheta[i])
        else:
            for i in range(3):
                tau[i] = tau[i] - (law[9 + i] * dtheta[i]) * (load[i] * load[i])
    if not _finite3(tau):
        # A diverged estimate must not reach the actuators (Controller.torque).
        state[11] += 1.0
        _pd_gravity_into(law, theta, dtheta, tau)
        if not _finite3(tau):
            tau[:] = 0.0
    clamped = False
    for i in range(3):
        value = min(max(tau[i], law[12 + i]), law[15 + i])
        if value != tau[i]:
            clamped = True
        out[i] = value
    if clamped:
        state[10] += 1.0


# The names the compiled law calls; rebound to the compiled functions by `compiled_torque`.
_gravity = compiled.gravity
_finite3 = _finite3_scalar
_pd_gravity_into = _pd_gravity_scalar
_COMPILED: dict[str, Any] = {}


def compiled_torque() -> Any:
    """
    Return the compiled law ``torque(law, K_b, state, θ, θ̇, q̂, q̂̇, F̂, t̂, t, out)``; needs numba.

    One `Controller.torque(estimate, θ, θ̇, t=t)` call (estimate time t̂ [s], F̂ [N m]) on
    the constants of `law_constants` and the running ``state`` (`law_state`, updated in
    place); the clamped τ [N m] is written to ``out`` (3,). Compiled (or loaded from numba's
    cache) at the first call of this function.
    """
    if not _COMPILED:
        from numba import njit

        global _gravity, _finite3, _pd_gravity_into
        compiled.drop_stale_cache(__file__, str(compiled.__file__))
        _gravity = compiled.compile_kernels()['gravity']
        _finite3 = njit(cache=True, inline='always')(_finite3_scalar)
        _pd_gravity_into = njit(cache=True)(_pd_gravity_scalar)
        _COMPILED['torque'] = njit(cache=True)(_torque)
    return _COMPILED['torque']

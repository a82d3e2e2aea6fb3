"""Time integration of the arm + beam model: fixed-step RK4 with sub-steps, adaptive reference.

The semi-discretised beam is stiff: the highest coupled mode is ~4·10³ rad/s at N = 8 and
~1.6·10⁴ rad/s at N = 16, beyond the classical RK4 stability limit ω h < 2√2 at h = 1 ms. The
fixed-step integrator therefore splits each publish period into n equal RK4 sub-steps with
ω_max h ≤ ``courant`` (default 1.0: the top mode then loses ~1 % of its energy per sub-step,
the first mode ~1e-12; docs/model.md "Integrators"), where ω_max is the largest linearised
frequency over the reachable poses. M(θ) depends only on θ2, θ3, so a grid over those two
angles bounds ω_max once, at construction.

A period is one uninterruptible call (compiled, or the numpy loop of sub-steps), so the number
of sub-steps is bounded (``max_substeps``; the ``sim.max_substeps`` parameter of the plant):
a stiffer beam or a lower rate than it allows is refused at construction, naming the
parameters that set ω_max, instead of running periods of minutes that no signal can stop.
The observer's exponential step needs steps in proportion to ω_max dt as well; it checks its
design model by the same rule (`check_substeps`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigh

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.model.compiled import period_kernel

FloatArray = NDArray[np.float64]

# RK4's stability interval on the imaginary axis is |ω h| < 2√2.
RK4_STABILITY_LIMIT = 2.0 * np.sqrt(2.0)
DEFAULT_COURANT = 1.0
#: Default bound on the RK4 sub-steps per period (``sim.max_substeps``): a period stays well
#: under a second on either path (docs/performance.md).
DEFAULT_MAX_SUBSTEPS = 1000
_POSE_GRID = 12


# ω_max by model parameters and grid: plant and observer usually share one model.
_OMEGA_MAX: dict[tuple[ModelParams, int], float] = {}


class SubstepLimitError(ParameterError):
    """The stiffest beam mode needs more RK4 sub-steps per period than allowed."""


def max_linearised_frequency(model: ArmBeamModel, n_grid: int = _POSE_GRID) -> float:
    """
    Largest natural frequency of the linearised free-arm system over all poses [rad/s].

    The max over an ``n_grid``² grid of θ2, θ3 ∈ [0, 2π) of √λ_max of K_q v = λ M_eff v, with
    the mode mass reduced by the free arm, M_eff = m_q I − M_θqᵀ M_θθ⁻¹ M_θq (at q = 0), times
    1.05 for poses between grid points.
    """
    key = (model.params, n_grid)
    if key in _OMEGA_MAX:
        return _OMEGA_MAX[key]
    stiffness = model.locked_stiffness(np.zeros(3))
    angles = np.linspace(0.0, 2.0 * np.pi, n_grid, endpoint=False)
    largest = 0.0
    q0 = np.zeros(model.n_modes)
    for t2 in angles:
        for t3 in angles:
            mass = model.mass_matrix(np.array([0.0, t2, t3]), q0).real
            m_tt, m_tq = mass[:3, :3], mass[:3, 3:]
            m_eff = mass[3:, 3:] - m_tq.T @ np.linalg.solve(m_tt, m_tq)
            lam = eigh(stiffness, m_eff, eigvals_only=True)
            largest = max(largest, float(np.sqrt(lam[-1])))
    _OMEGA_MAX[key] = 1.05 * largest
    return _OMEGA_MAX[key]


def check_substeps(model: ArmBeamModel, dt: float, max_substeps: int,
                   courant: float = DEFAULT_COURANT, scope: str = '') -> float:
    """
    Return the sub-steps n = ω_max dt / courant a period dt [s] needs; raise if above the bound.

    ``model`` is the plant's or the observer's design model (``scope`` '' or 'observer.', the
    prefix of the parameters named). `SubstepLimitError` when n exceeds ``max_substeps`` or is
    not finite, in one line naming ``sim.max_substeps``, the rate and the parameters that set
    ω_max (EI, ρK, l, N; the arm's inertia a little).
    """
    omega_max = max_linearised_frequency(model)
    needed = omega_max * dt / courant
    if not needed <= max_substeps:
        whose = "the observer design model's" if scope else 'the'
        names = ', '.join(f'{scope}beam.{name}' for name in ('flexural_rigidity',
                                                             'linear_density', 'length'))
        msg = (f'parameter sim.max_substeps: {whose} stiffest beam mode (ω_max = '
               f'{omega_max:.3g} rad/s, set by {names} and {scope}beam.modes) needs '
               f'{needed:.3g} sub-steps per period 1/sim.rate_hz = {dt:.3g} s, more than '
               f'sim.max_substeps = {max_substeps}: lower {scope}beam.modes, check the beam '
               f'parameters or raise sim.rate_hz')
        raise SubstepLimitError(msg)
    return needed


def rk4_step(f: Callable[[FloatArray], FloatArray], x: FloatArray, h: float) -> FloatArray:
    """Return the state after one classical Runge–Kutta step h [s] of ẋ = f(x) from x."""
    k1 = f(x)
    k2 = f(x + (0.5 * h) * k1)
    k3 = f(x + (0.5 * h) * k2)
    k4 = f(x + h * k3)
    result: FloatArray = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return result


class FixedStepIntegrator:
    """
    Advance the model one period dt [s] (1/sim.rate_hz) with the torque held, by n RK4 sub-steps.

    n = ⌈ω_max dt / courant⌉ (``substeps``, sub-step ``h`` = dt/n [s], both settable), with
    courant < 2√2 bounding ω_max h (smaller is more accurate); `SubstepLimitError` before any
    kernel is compiled when n exceeds ``max_substeps`` (None: no bound). ``omega_max``: the
    bound on the highest linearised frequency [rad/s]. ``kernel``: the compiled
    `flexbeam_sim.model.compiled.PeriodKernel` chosen by ``kernels`` (``sim.kernels``,
    `use_compiled`), or None for the numpy path.

    ``advance(x, τ, info)``, the plant's hot path, advances x = [θ, q, θ̇, q̇] (C-contiguous
    float64) in place by dt with τ [N m] held and writes info = [status, W, E]: status 1 if
    x(t + dt) is finite, 0 if not, −1 if τ is not finite (x untouched); W = τ·(θ(t + dt) −
    θ(t)) [J], the exact work of the held torque; E = E(x(t + dt)) [J] when compiled and
    status is 1, NaN on the numpy path (`BlowupMonitor.record` computes it when due).
    Compiled, it is `PeriodKernel.advance` itself (no allocation, no Python frame).
    """

    def __init__(self, model: ArmBeamModel, dt: float, courant: float = DEFAULT_COURANT,
                 max_substeps: int | None = DEFAULT_MAX_SUBSTEPS, kernels: str = 'auto') -> None:
        if not 0.0 < courant < RK4_STABILITY_LIMIT:
            msg = f'courant must be in (0, {RK4_STABILITY_LIMIT:.3f}), got {courant}'
            raise ValueError(msg)
        if not dt > 0.0:
            msg = f'dt must be > 0, got {dt}'
            raise ValueError(msg)
        self.model = model
        self.dt = dt
        self.omega_max = max_linearised_frequency(model)
        if max_substeps is not None:
            check_substeps(model, dt, max_substeps, courant)
        # The same RK4 sub-steps in compiled code (sim.kernels, flexbeam_sim.model.compiled);
        # None: the numpy path below.
        self.kernel = period_kernel(model, kernels)
        self.advance: Callable[[FloatArray, FloatArray, FloatArray], None] = (
            self._advance_numpy if self.kernel is None else self.kernel.advance)
        self._substeps = max(1, int(np.ceil(self.omega_max * dt / courant)))
        self._h = dt / self._substeps
        self._sync_kernel()

    @property
    def substeps(self) -> int:
        """Number n of RK4 sub-steps per period."""
        return self._substeps

    @substeps.setter
    def substeps(self, value: int) -> None:
        self._substeps = int(value)
        self._sync_kernel()

    @property
    def h(self) -> float:
        """RK4 sub-step [s]."""
        return self._h

    @h.setter
    def h(self, value: float) -> None:
        self._h = float(value)
        self._sync_kernel()

    def _sync_kernel(self) -> None:
        # The compiled advance reads n and h from its own buffer, not from these attributes.
        if self.kernel is not None:
            self.kernel.set_substeps(self._h, self._substeps)

    def step(self, x: FloatArray, tau: FloatArray) -> FloatArray:
        """Return the state at t + dt from x = [θ, q, θ̇, q̇] with τ [N m] held (x unchanged)."""
        if self.kernel is not None:
            return self.kernel(x, tau, self._h, self._substeps)
        return self._numpy_period(x, tau)

    def _advance_numpy(self, x: FloatArray, tau: FloatArray, info: FloatArray) -> None:
        # `advance` on the numpy path (see the class docstring).
        if not np.isfinite(tau).all():
            info[0] = -1.0
            return
        theta = x[:3].copy()
        with np.errstate(over='ignore', invalid='ignore'):
            x[:] = self._numpy_period(x, tau)
            info[1] = float(tau @ (x[:3] - theta))
        info[0] = 1.0 if np.isfinite(x).all() else 0.0
        info[2] = np.nan

    def _numpy_period(self, x: FloatArray, tau: FloatArray) -> FloatArray:
        rhs = self.model.rhs

        def f(y: FloatArray) -> FloatArray:
            return rhs(y, tau)

        for _ in range(self.substeps):
            x = rk4_step(f, x, self.h)
        return x


def integrate_reference(
    model: ArmBeamModel,
    x0: FloatArray,
    t_eval: FloatArray,
    torque: Callable[[float, FloatArray], FloatArray] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> FloatArray:
    """
    Integrate the model with scipy's adaptive DOP853, the accuracy reference for the tests.

    Returns the states at the increasing times ``t_eval`` [s] from x0 at t_eval[0], under
    τ(t, x) [N m] (zero if omitted), with solve_ivp's ``rtol``, ``atol``.
    """
    # Imported here: the observer (flexbeam eval) imports this module for `check_substeps` only
    # and need not pay for scipy.integrate.
    from scipy.integrate import solve_ivp

    zero = np.zeros(3)

    def f(t: float, x: FloatArray) -> FloatArray:
        return model.rhs(x, zero if torque is None else torque(t, x))

    sol = solve_ivp(f, (float(t_eval[0]), float(t_eval[-1])), x0, method='DOP853',
                    t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        msg = f'reference integration failed: {sol.message}'
        raise RuntimeError(msg)
    result: FloatArray = sol.y.T
    return result

"""Convergence in the number of modes N of u(t,l), EI u''(t,0) and EI u'''(t,0).

A 2 s run from the paper's initial pose, g = 0, driven by the prescribed smooth torque
τ(t) = A sin³(πt) (C² at t = 0, zero mean: the arm turns and comes back to rest). Each
quantity is sampled every 50 ms and compared with a finer discretisation. Time integration:
RK4 with the fixed integrator's sub-step (ω_max h ≤ 1) and τ(t) evaluated inside the stages,
so the input stays smooth; its error (checked below) is far below the spatial errors tested.
"""

import functools
import itertools

import numpy as np
import pytest

from flexbeam_sim.integrators import FixedStepIntegrator, rk4_step
from flexbeam_sim.model import ArmBeamModel, ModelParams

AMPLITUDE = np.array([2.0, -1.0, 0.5])
THETA0 = np.array([2.2, 1.7, 0.2])


def torque(t: float) -> np.ndarray:
    return AMPLITUDE * np.sin(np.pi * t) ** 3


@functools.cache
def run(n_modes: int, courant: float = 1.0, duration: float = 2.0) -> np.ndarray:
    """
    Samples [u(t,l), EIu''(0) fs, EIu'''(0) fs, EIu''(0) modal, EIu'''(0) modal].

    Cached, read-only: the tests share the runs (N = 12 costs ≈ 6 s).
    """
    model = ArmBeamModel(ModelParams(modes=n_modes, gravity=0.0))
    steps_per_sample = round(0.05 / FixedStepIntegrator(model, 1e-3, courant=courant).h)
    h = 0.05 / steps_per_sample
    n = model.n_dof

    def f(z: np.ndarray) -> np.ndarray:
        # Time enters through the torque; it is carried as an extra state with dt/dt = 1.
        return np.r_[model.rhs(z[:-1], torque(z[-1])), 1.0]

    y = np.r_[model.state(THETA0), 0.0]
    out = []
    for _ in range(round(duration / 0.05)):
        for _ in range(steps_per_sample):
            y = rk4_step(f, y, h)
        x, t = y[:-1], y[-1]
        acc = model.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], torque(t))
        out.append([model.tip_deflection(x[3:n]), *model.root_loads(x, *acc),
                    *model.root_loads_modal(x[3:n])])
    samples = np.array(out)
    samples.flags.writeable = False
    return samples


def relative_errors(ns, reference):
    ref = run(reference)
    scale = np.abs(ref).max(axis=0)
    return {n: np.abs(run(n) - ref).max(axis=0) / scale for n in ns}


def observed_order(err_coarse, err_fine, n_coarse, n_fine):
    return np.log(err_coarse / err_fine) / np.log(n_fine / n_coarse)


def test_time_integration_error_is_negligible():
    fine, coarse = run(6, courant=0.5), run(6, courant=1.0)
    assert np.abs(fine - coarse).max(axis=0).max() / np.abs(fine).max() < 1e-8


def test_convergence_rates_force_summation_fast_modal_slow():
    err = relative_errors((2, 3, 4, 6), reference=12)
    # Measured against N = 16 (docs/model.md): at N = 6 tip 5.1e-7, force-summation moment
    # 4.0e-8 and shear 3.1e-8, modal moment 2.8e-4 and modal shear 5.3e-3.
    tip, fs_moment, fs_shear, modal_moment, modal_shear = observed_order(err[2], err[6], 2, 6)
    assert tip > 4.0
    assert fs_moment > 4.5
    assert fs_shear > 4.5
    assert 1.5 < modal_moment < 3.0
    assert 0.8 < modal_shear < 1.8
    # Force summation is as accurate as the deflection, the modal shear is not.
    assert err[6][2] < 1e-7
    assert err[6][4] > 1e4 * err[6][2]
    for quantity in range(5):
        values = [err[n][quantity] for n in (2, 3, 4, 6)]
        assert all(a > b for a, b in itertools.pairwise(values))


def test_rates_hold_up_to_the_default_modes():
    # The claim of the sweep below (the rates from N = 2 hold up to the default N = 8)
    # against the N = 12 reference of the test above (cached: one more run, N = 8, in CI).
    # Measured: orders 5.1 (tip), 5.6 and 5.5 (force summation), 2.5 (modal moment).
    err = relative_errors((2, 8), reference=12)
    tip, fs_moment, fs_shear, modal_moment, _ = observed_order(err[2], err[8], 2, 8)
    assert min(tip, fs_moment, fs_shear) > 4.0
    assert modal_moment < 3.0


@pytest.mark.slow
def test_convergence_sweep_to_sixteen_modes():
    err = relative_errors((2, 4, 8), reference=16)
    for name, k in (('tip', 0), ('fs moment', 1), ('fs shear', 2)):
        assert observed_order(err[2][k], err[8][k], 2, 8) > 4.0, name
    assert observed_order(err[2][4], err[8][4], 2, 8) < 2.0

"""The compiled kernel of the floating-frame / stiffening model gives the numpy path's numbers.

The reference is ``ArmBeamModel`` (``rhs``, ``energy``, ``root_loads``: ``_extra_terms`` and
the g(q) path of ``accelerations``), for the floating frame only, stiffening only and both, with
beam weight and modal damping off and on, N = 4 and 8.
"""

import itertools

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.plant import Plant

from .kernel_checks import assert_energy_and_root_loads_match, random_state

pytest.importorskip('numba')

TERMS = [
    {'floating_frame': True},
    {'geometric_stiffening': True},
    {'floating_frame': True, 'geometric_stiffening': True},
]
LOADS = [{}, {'beam_weight': True}, {'damping_ratio': 0.01},
         {'beam_weight': True, 'damping_ratio': 0.01}]
CASES = [{**terms, **loads, 'modes': modes}
         for terms, loads, modes in itertools.product(TERMS, LOADS, (4, 8))]
POSE = np.array([2.2, 1.7, 0.2])


def case_id(kwargs: dict) -> str:
    return '-'.join(f'{k}={v}' for k, v in kwargs.items())


@pytest.mark.parametrize('kwargs', CASES, ids=case_id)
def test_compiled_rhs_energy_and_root_loads_equal_the_model(kwargs, rng):
    model = ArmBeamModel(ModelParams(**kwargs))
    f = compiled.rhs_function(model)
    kernel = compiled.period_kernel(model)
    assert f is not None
    assert kernel is not None
    for _ in range(30):
        x, tau = random_state(model, rng), 10.0 * rng.normal(size=3)
        expected = model.rhs(x, tau)
        np.testing.assert_allclose(f(x, tau), expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())
        assert_energy_and_root_loads_match(kernel, model, x, tau)


@pytest.mark.parametrize('kwargs', CASES, ids=case_id)
def test_the_extra_terms_change_the_rhs(kwargs, rng):
    # The terms are really in the compiled rhs: it differs from the paper model's (the same
    # model with both switches off) by what the numpy path's extra terms add.
    model = ArmBeamModel(ModelParams(**kwargs))
    paper = ArmBeamModel(ModelParams(**{**kwargs, 'floating_frame': False,
                                        'geometric_stiffening': False}))
    f, f_paper = compiled.rhs_function(model), compiled.rhs_function(paper)
    assert f is not None
    assert f_paper is not None
    x, tau = random_state(model, rng), 10.0 * rng.normal(size=3)
    extra = model.rhs(x, tau) - paper.rhs(x, tau)
    assert np.abs(extra).max() > 1e-6 * np.abs(paper.rhs(x, tau)).max()
    np.testing.assert_allclose(f(x, tau) - f_paper(x, tau), extra, rtol=1e-8,
                               atol=1e-11 * np.abs(paper.rhs(x, tau)).max())


def test_packed_constants_unpack_to_the_kernel_constants():
    # The mode count of the packed layout (4N + 2N² entries after the head) and the switches.
    for modes in (1, 2, 3, 8, 17, 40):
        model = ArmBeamModel(ModelParams.preset_params('physical', modes=modes))
        kc = model.kernel_constants()
        c, mu, mu1, p, h, k, damping, weight, floating, stiffening, h0, h1 = (
            compiled.unpack(compiled.packed_constants(model)))
        assert (weight, floating, stiffening) == (True, True, True)
        assert c.tolist() == [model.L1, model.L2, model.L3, model.L2g, model.L3g, model.m2,
                              model.m3, model.rho, model.l, model.g, model.m0, model.S1,
                              model.J, model.m_q, *kc.scalars[14:18], model.EI]
        column_major = (modes, modes)
        for got, expected in ((mu, kc.mu), (mu1, kc.mu1), (p, model.p), (h, model.h),
                              (k, model.K), (damping, model.damping),
                              (h0.reshape(column_major, order='F'), model.H0),
                              (h1.reshape(column_major, order='F'), model.H1)):
            np.testing.assert_array_equal(got, expected)
    paper = ArmBeamModel(ModelParams(modes=5, beam_weight=True))
    unpacked = compiled.unpack(compiled.packed_constants(paper))
    assert unpacked[7:10] == (True, False, False)
    np.testing.assert_array_equal(unpacked[5], paper.K)
    np.testing.assert_array_equal(unpacked[6], np.zeros(5))  # undamped


def test_kernel_constants_are_the_models_terms():
    # μ and μ1 give the links' M and G of ArmBeamModel; the Schur scalars are p·p/m_q, …
    model = ArmBeamModel(ModelParams(modes=4))
    kc = model.kernel_constants()
    theta = np.array([0.3, 1.1, -0.4])
    c2, c3, c23 = np.cos(theta[1]), np.cos(theta[2]), np.cos(theta[1] + theta[2])
    a = np.array([[kc.mu[0], kc.mu[1] * c2, kc.mu[2] * c23],
                  [kc.mu[1] * c2, kc.mu[3], kc.mu[4] * c3],
                  [kc.mu[2] * c23, kc.mu[4] * c3, kc.mu[5]]])
    t = np.tril(np.ones((3, 3)))
    be = model.beta(theta)
    np.testing.assert_allclose(t.T @ a @ t + model.m0 * np.outer(be, be), model.M(theta),
                               rtol=1e-14)
    phi = np.cumsum(theta)
    gravity = model.g * (t.T @ (kc.mu1 * np.cos(phi)))
    np.testing.assert_allclose(gravity, model.G(theta), rtol=1e-14)
    mq = model.m_q
    np.testing.assert_allclose(kc.scalars[14:17], [model.p @ model.p / mq,
                                                   model.p @ model.h / mq,
                                                   model.h @ model.h / mq], rtol=1e-15)
    assert kc.scalars[17] == model.L3 * model.l + 0.5 * model.l**2
    assert (kc.beam_weight, kc.floating_frame, kc.geometric_stiffening) == (False,) * 3


def numpy_plant(model: ArmBeamModel, **kwargs) -> Plant:
    plant = Plant(model, kernels='numpy', **kwargs)
    assert plant.integrator.kernel is None
    return plant


RUNS = ([{**terms, **loads, 'modes': 4} for terms, loads in itertools.product(TERMS, LOADS[::3])]
        + [{**TERMS[2], **loads, 'modes': 8} for loads in LOADS[::3]])


@pytest.mark.parametrize('kwargs', RUNS, ids=case_id)
def test_one_second_compiled_run_equals_the_numpy_plant(kwargs):
    # 1000 periods of 1 ms, the arm driven around the pose (τ = G(θ) + sin), period by period.
    model = ArmBeamModel(ModelParams(**kwargs))
    fast = Plant(model, theta0=POSE, tip0=0.03)
    slow = numpy_plant(model, theta0=POSE, tip0=0.03)
    assert fast.integrator.kernel is not None
    assert fast.integrator.substeps == slow.integrator.substeps
    worst = 0.0
    for k in range(1000):
        tau = model.G(slow.state[:3]) + 2.0 * np.sin(0.01 * k + np.arange(3))
        fast.step(tau)
        slow.step(tau.copy())
        worst = max(worst, float(np.abs(fast.state - slow.state).max()
                                 / np.abs(slow.state).max()))
    assert worst <= 1e-10
    assert abs(fast.state[3:model.n_dof]).max() > 1e-3  # the beam moved
    assert fast.blowup.work == pytest.approx(slow.blowup.work, rel=1e-10, abs=1e-12)
    assert fast._info[2] == pytest.approx(model.energy(fast.state), rel=1e-12)
    truth = slow.truth([model.l])
    np.testing.assert_allclose(fast.root_loads(), (truth.root_moment, truth.root_shear),
                               rtol=1e-9)


@pytest.mark.parametrize('modes', [4, 8])
def test_undamped_unforced_full_model_conserves_energy(modes):
    # Weight, floating frame and stiffening on, ζ = 0, τ = 0: E(x) is a first integral of the
    # exact flow; RK4's drift over 0.3 s is small, and the numpy path's.
    params = ModelParams.preset_params('physical', modes=modes, damping_ratio=0.0)
    model = ArmBeamModel(params)
    fast = Plant(model, theta0=POSE, tip0=0.05)
    slow = numpy_plant(model, theta0=POSE, tip0=0.05)
    e0 = model.energy(fast.state)
    zero = np.zeros(3)
    drift_fast = drift_slow = kinetic = 0.0
    for _ in range(300):
        fast.step(zero)
        slow.step(zero)
        drift_fast = max(drift_fast, abs(fast._info[2] - e0))
        drift_slow = max(drift_slow, abs(model.energy(slow.state) - e0))
        kinetic = max(kinetic, float(model.kinetic_energy(slow.state)))
    assert kinetic > 10.0  # the arm fell under gravity (E is measured from joint 1's height)
    # Measured: 1.6e-6 J (N = 4, one sub-step) and 7.3e-8 J (N = 8, four), the paper model
    # with weight 1.5e-6 and 6.8e-8 J, of 68 J of kinetic energy.
    assert drift_fast < 1e-7 * kinetic
    assert drift_fast == pytest.approx(drift_slow, rel=1e-3, abs=1e-12)


def test_compiled_closed_loop_runs_a_full_model_plant():
    # A full-model plant with the paper observer: the compiled loop supports it (it asks only
    # that the plant's period be compiled), its `advance_period` switches the extra terms on
    # from the packed constants: the Python loop's run (the same kernels), bit for bit.
    from flexbeam_bringup.sil import ClosedLoop
    from flexbeam_msgs_py.params.schema import load_parameters

    overrides = ['model.preset:=physical', 'observer.model.preset:=paper']
    ours, theirs = (ClosedLoop(load_parameters(None, overrides)) for _ in range(2))
    assert ours.plant.model.params.floating_frame
    assert not ours.observer.model.params.floating_frame
    assert ours.compiled_loop_used()
    theirs.python_loop = True
    summaries = [loop.run(0.3) for loop in (ours, theirs)]
    assert summaries[0].steps == summaries[1].steps == 300
    assert abs(ours.plant.state[3:ours.plant.model.n_dof]).max() > 1e-4  # the beam moved
    np.testing.assert_array_equal(ours.plant.state, theirs.plant.state)
    np.testing.assert_array_equal(ours.observer._x, theirs.observer._x)
    np.testing.assert_array_equal(ours.held, theirs.held)
    assert ours.plant.blowup._work == theirs.plant.blowup._work

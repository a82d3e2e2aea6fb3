"""Sample handling: validation, position-only input (velocity filter), non-uniform times."""

import itertools
import math

import numpy as np
from observer_scenario import PlantRecord, parameters, replay
import pytest

from flexbeam_msgs_py.errors import MessageError
from flexbeam_observer.observer import Observer
from flexbeam_observer.velocity_filter import VelocityFilter
from flexbeam_sim.model import ArmBeamModel, ModelParams

THETA = np.array([2.2, 1.7, 0.2])
RATE = np.array([0.1, -0.2, 0.3])
TAU = np.array([10.0, 5.0, 1.0])


@pytest.fixture(scope='module')
def model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams.from_parameters(parameters(), scope='observer'))


def _started(model: ArmBeamModel) -> Observer:
    observer = Observer(model, parameters())
    observer.update(0.0, THETA, RATE, TAU)
    observer.update(1e-3, THETA + 1e-4, RATE, TAU)
    return observer


BAD_SAMPLES = [
    ((2e-3, [np.nan, 1.7, 0.2], RATE, TAU), 'position must be finite'),
    ((2e-3, THETA, [0.1, np.inf, 0.3], TAU), 'velocity must be finite'),
    ((2e-3, THETA, RATE, [1.0, 2.0, -np.inf]), 'effort must be finite'),
    ((2e-3, [2.2, 1.7], RATE, TAU), 'position must have 3 values'),
    ((2e-3, THETA, [0.1, 0.2, 0.3, 0.4], TAU), 'velocity must have 3 values'),
    ((2e-3, THETA, RATE, [[1.0, 2.0, 3.0]]), 'effort must have 3 values'),
    ((1e-3, THETA, RATE, TAU), 'not after the previous sample'),
    ((0.5e-3, THETA, RATE, TAU), 'not after the previous sample'),
    ((math.nan, THETA, RATE, TAU), 'sample time must be finite'),
    (('soon', THETA, RATE, TAU), 'sample time must be a number'),
    ((2e-3, ['a', 'b', 'c'], RATE, TAU), 'position must be 3 numbers'),
]


@pytest.mark.parametrize(('sample', 'reason'), BAD_SAMPLES)
def test_bad_sample_is_rejected_and_changes_nothing(model: ArmBeamModel, sample: tuple,
                                                    reason: str) -> None:
    observer = _started(model)
    clean = _started(model)
    before, t_before = observer.state, observer.t
    with pytest.raises(MessageError, match=reason):
        observer.update(*sample)
    np.testing.assert_array_equal(observer.state, before)
    assert observer.t == t_before
    # The next good sample gives exactly what an observer that never saw the bad one gives.
    good = observer.update(2e-3, THETA + 2e-4, RATE, TAU)
    np.testing.assert_array_equal(good.state, clean.update(2e-3, THETA + 2e-4, RATE, TAU).state)


def test_bad_first_sample_leaves_the_observer_uninitialised(model: ArmBeamModel) -> None:
    observer = Observer(model, parameters())
    with pytest.raises(MessageError, match='position must be finite'):
        observer.update(0.0, [np.nan, 0.0, 0.0], RATE, TAU)
    assert not observer.initialised
    estimate = observer.update(0.0, THETA, RATE, TAU)
    # First sample: θ̂ = θ + offset (0.05 rad each, our default; the paper gives none).
    np.testing.assert_allclose(estimate.theta, THETA + 0.05)
    np.testing.assert_array_equal(estimate.dtheta, 0.0)
    np.testing.assert_array_equal(estimate.q, 0.0)


def test_position_only_input_is_announced_once(model: ArmBeamModel) -> None:
    observer = Observer(model, parameters())
    first = observer.update(0.0, THETA, None, TAU)
    assert first.velocity_estimated
    notice = observer.take_notice()
    assert notice is not None
    assert 'velocity_filter_hz' in notice
    assert '50 Hz' in notice
    second = observer.update(1e-3, THETA, [], TAU)  # an empty JointState.velocity
    assert second.velocity_estimated
    assert observer.take_notice() is None
    assert not observer.update(2e-3, THETA, RATE, TAU).velocity_estimated


def test_position_only_observer_converges(paper_plant: PlantRecord) -> None:
    # The first 2 s of the paper scenario, positions only: θ̇ from the 50 Hz dirty derivative.
    # Its lag (≈ 4.5 ms) costs little: ‖θ̃‖ at 2 s is within 10 % of the observer fed θ̇.
    head = 2001
    plant = PlantRecord(paper_plant.t[:head], paper_plant.x[:head], paper_plant.tau[:head],
                        paper_plant.model)
    params = parameters()
    with_rate = replay(Observer(plant.model, params), plant)
    without = replay(Observer(plant.model, params), plant, velocity=False)
    assert without.theta[-1] < 0.25 * without.theta[0]
    assert without.theta[-1] == pytest.approx(with_rate.theta[-1], rel=0.10)


def test_non_uniform_sample_times(paper_plant: PlantRecord) -> None:
    # Drop a random 40 % of the 1 kHz samples of the first 2 s (gaps of 1-6 ms): the observer
    # integrates each interval as it comes and ends within 1 % of the uniform run, relative to
    # the initial error.
    rng = np.random.default_rng(3)
    head = 2001
    keep = np.sort(np.concatenate(([0, head - 1],
                                   rng.choice(np.arange(1, head - 1), 1200, replace=False))))
    plant = PlantRecord(paper_plant.t[:head], paper_plant.x[:head], paper_plant.tau[:head],
                        paper_plant.model)
    sparse = PlantRecord(plant.t[keep], plant.x[keep], plant.tau[keep], plant.model)
    # The torque is held between kept samples only approximately (the plant changed it at the
    # dropped ones), so this checks robustness, not exactness.
    uniform = replay(Observer(plant.model, parameters()), plant)
    jittered = replay(Observer(plant.model, parameters()), sparse)
    assert abs(jittered.theta[-1] - uniform.theta[-1]) < 0.01 * uniform.theta[0]


def test_velocity_filter_is_exact_for_a_ramp() -> None:
    # H(s) = s ω²/(s² + √2 ω s + ω²) has unit gain at DC on the derivative: a ramp of slope a
    # gives a after the transient (decay e^{-ω t/√2}); the first-order hold makes the result
    # independent of where the ramp is sampled.
    slope = 0.7
    uniform = VelocityFilter(20.0, np.zeros(3))
    jittered = VelocityFilter(20.0, np.zeros(3))
    times = np.linspace(0.0, 1.0, 1001)
    rng = np.random.default_rng(0)
    uneven = np.sort(np.concatenate(([0.0, 1.0], rng.uniform(0.0, 1.0, 300))))
    for a, b in itertools.pairwise(times):
        rate = uniform.update(b - a, np.full(3, slope * b))
    for a, b in itertools.pairwise(uneven):
        other = jittered.update(b - a, np.full(3, slope * b))
    np.testing.assert_allclose(rate, slope, rtol=1e-9)
    np.testing.assert_allclose(other, rate, rtol=1e-12)


def test_velocity_filter_gain_at_its_cut_off() -> None:
    # At ω = ω_c the low-pass part has gain 1/√2 and phase −90°: θ = sin ω t, θ̇ = ω cos ω t,
    # gives the rate estimate (ω/√2) cos(ω t − π/2) = (ω/√2) sin ω t after the transient.
    cutoff = 5.0
    omega = 2.0 * np.pi * cutoff
    dt = 1e-4
    f = VelocityFilter(cutoff, np.zeros(1))
    times = np.arange(1, 20001) * dt
    rates = np.array([f.update(dt, np.array([np.sin(omega * t)]))[0] for t in times])
    late = times > 1.0
    expected = omega / np.sqrt(2.0) * np.sin(omega * times[late])
    np.testing.assert_allclose(rates[late], expected, atol=2e-3 * omega)


def test_velocity_filter_rejects_a_bad_cut_off() -> None:
    with pytest.raises(ValueError, match='positive frequency'):
        VelocityFilter(0.0, np.zeros(3))


def test_restart_after_a_gap(model: ArmBeamModel) -> None:
    # After a gap (input guard RESTART): θ̂ = θ, dθ̂/dt = θ̇, q̂ = q̂̇ = 0, no offset; the held
    # torque is the one given.
    observer = _started(model)
    observer.restart(5.0, THETA, RATE, TAU)
    n = model.n_dof
    state = observer.state
    np.testing.assert_array_equal(state[:3], THETA)
    np.testing.assert_array_equal(state[n:n + 3], RATE)
    np.testing.assert_array_equal(state[3:n], 0.0)
    assert observer.t == 5.0
    estimate = observer.update(5.001, THETA, RATE, TAU)
    assert np.all(np.isfinite(estimate.state))


def test_reset_rejects_a_bad_state(model: ArmBeamModel) -> None:
    observer = _started(model)
    before = observer.state
    with pytest.raises(MessageError, match='observer state must be'):
        observer.reset(1.0, np.zeros(5), THETA, RATE)
    np.testing.assert_array_equal(observer.state, before)


def test_physical_observer_model_runs(model: ArmBeamModel) -> None:
    # Observer model with weight, floating frame, stiffening and damping (not affine: J by
    # differences). At rest at θd with its own static load the estimate barely moves.
    params = parameters('observer.model.preset:=physical', 'observer.initial_offset:=[0, 0, 0]')
    physical = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    observer = Observer(physical, params)
    theta_d = observer.config.design_positions
    q_static = physical.locked_static_deflection(theta_d)
    tau = physical.beam_weight_torque(theta_d) + physical.G(theta_d)
    observer.reset(0.0, physical.state(theta_d, q_static), theta_d, np.zeros(3), tau)
    for k in range(1, 51):
        estimate = observer.update(k * 1e-3, theta_d, np.zeros(3), tau)
    np.testing.assert_allclose(estimate.q, q_static, atol=1e-6 * np.abs(q_static).max())
    assert observer.error_poles().slowest_decay_rate > 0.0


def test_a_design_model_too_stiff_for_the_rate_is_refused_at_start() -> None:
    # Each update of such a model took seconds to forever (observer.beam.flexural_rigidity
    # 1e30 needs 8e14 steps per period): refused by the plant's rule, naming the observer's
    # parameters (issue 14, item 4).
    from flexbeam_msgs_py.params.schema import load_parameters
    from flexbeam_sim.integrators import SubstepLimitError

    params = load_parameters(None, ['observer.beam.flexural_rigidity:=1e30'])
    stiff = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    with pytest.raises(SubstepLimitError, match=r'sim\.max_substeps.*observer\.beam\.'
                       r'flexural_rigidity.*observer\.beam\.modes'):
        Observer(stiff, params)

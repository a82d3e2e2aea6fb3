"""Thousands of hostile samples into the observer (and controller) cores behind the input guard.

The wiring under test is the one every entry point uses (docs/robustness.md): a sample passes
`InputGuard.admit`; DROP → ignored, RESTART → `Observer.restart`, ACCEPT → `Observer.update`.
Whatever comes in, nothing may raise and the observer state must stay finite.
"""

from dataclasses import dataclass
import math
import warnings

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.node.input_guard import InputGuard, Verdict
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

H = 1e-3
JOINTS = ('joint1', 'joint2', 'joint3')
THETA0 = np.array([2.2, 1.7, 0.2])


@pytest.fixture(scope='module')
def params():
    return load_parameters(None, ['beam.modes:=4'])


@pytest.fixture(scope='module')
def model(params):
    return ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))


def make_guard(params) -> InputGuard:
    return InputGuard(
        'observer /joint_states',
        {'position': 3, 'velocity': 3, 'effort': 3},
        H,
        optional=frozenset({'velocity'}),
        gap_periods=params['input.gap_periods'],
        warn=lambda _: None,
    )


def feed(guard: InputGuard, observer: Observer, t, names, position, velocity, effort):
    """The entry-point wiring: guard first, then the observer."""
    admission = guard.admit(
        t, names=names, joints=JOINTS, position=position, velocity=velocity, effort=effort
    )
    if admission.verdict is Verdict.DROP:
        return None
    vel = None if np.size(velocity) == 0 else velocity
    if admission.verdict is Verdict.RESTART and observer.initialised:
        observer.restart(float(t), position, vel)
        return None
    return observer.update(float(t), position, vel, effort)


bad_float = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e12, 0.0])
corruption = st.sampled_from(
    [
        'none',
        'none',
        'none',
        'nan_position',
        'inf_velocity',
        'huge_effort',
        'short',
        'long',
        'nested',
        'text',
        'missing_name',
        'duplicate_name',
        'repeat_time',
        'backwards',
        'gap',
        'far_future',
        'nan_time',
        'reset',
        'no_velocity',
        'big_but_valid',
    ]
)


@settings(max_examples=40)
@given(st.lists(st.tuples(corruption, bad_float, st.floats(-0.5, 0.5)), min_size=20, max_size=80))
def test_hostile_joint_states_never_break_the_observer(params, model, events):
    guard = make_guard(params)
    observer = Observer(model, params)
    t = 0.0
    for kind, bad, wiggle in events:
        t += H
        names: object = list(JOINTS)
        position: object = THETA0 + 0.01 * wiggle
        velocity: object = np.full(3, wiggle)
        effort: object = np.array([100.0, 30.0, 3.0]) * (1 + wiggle)
        stamp: object = t
        if kind == 'nan_position':
            position = [bad if not math.isfinite(bad) else math.nan, 0.0, 0.0]
        elif kind == 'inf_velocity':
            velocity = [0.0, math.inf, 0.0]
        elif kind == 'huge_effort':
            effort = [bad, 0.0, 0.0]
        elif kind == 'short':
            position = [1.0, 2.0]
        elif kind == 'long':
            effort = np.zeros(7)
        elif kind == 'nested':
            velocity = [[0.0, 0.0, 0.0]]
        elif kind == 'text':
            position = ['a', 'b', 'c']
        elif kind == 'missing_name':
            names = ['joint1', 'joint3']
        elif kind == 'duplicate_name':
            names = ['joint1', 'joint2', 'joint2', 'joint3']
        elif kind == 'repeat_time':
            t -= H
            stamp = t
        elif kind == 'backwards':
            stamp = t - 5 * H
        elif kind == 'gap':
            t += 0.5
            stamp = t
        elif kind == 'far_future':
            t += 1e6
            stamp = t
        elif kind == 'nan_time':
            stamp = bad if not math.isfinite(bad) else math.nan
        elif kind == 'reset':
            t = 0.0
            stamp = t
        elif kind == 'no_velocity':
            velocity = []
        elif kind == 'big_but_valid':
            velocity = np.full(3, 50.0 * wiggle)
        estimate = feed(guard, observer, stamp, names, position, velocity, effort)
        if observer.initialised:
            assert np.all(np.isfinite(observer.state))
        if estimate is not None:
            assert np.all(np.isfinite(estimate.state))
            assert np.all(np.isfinite(estimate.joint_load))
            assert math.isfinite(estimate.root_shear)
    assert guard.accepted + guard.dropped == len(events)


# --- controller -------------------------------------------------------------------------------


@dataclass(frozen=True)
class BeamEstimateStub:
    """Just the fields `Controller.torque` reads (flexbeam_controller.controller.BeamEstimate)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    joint_load: np.ndarray


any_float = st.floats(allow_nan=True, allow_infinity=True)
vector3 = st.lists(any_float, min_size=3, max_size=3).map(np.array)


@pytest.fixture(scope='module')
def controller_params():
    return load_parameters(None, ['beam.modes:=4', 'controller.torque_limits:=[80.0, 40.0, 9.0]'])


@pytest.fixture(scope='module')
def controller(controller_params, model):
    return Controller(model, controller_params)


@settings(max_examples=300)
@given(
    vector3,
    vector3,
    st.lists(any_float, min_size=4, max_size=4).map(np.array),
    st.lists(any_float, min_size=4, max_size=4).map(np.array),
    vector3,
    any_float,
)
def test_controller_torque_is_finite_and_within_limits_for_any_input(
    controller, theta, dtheta, q, dq, load, age
):
    estimate = BeamEstimateStub(1.0, q, dq, load)
    limits = controller.limits
    # Production numpy settings: floating-point trouble warns, it does not raise.
    with np.errstate(all='warn'), warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        tau = controller.torque(estimate, theta, dtheta, t=1.0 + abs(age))
    assert tau.shape == (3,)
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= limits)


def test_watchdog_ignores_a_stale_estimate(controller):
    theta = np.array([2.25, 1.75, 0.15])
    dtheta = np.array([0.1, -0.2, 0.3])
    wild = BeamEstimateStub(0.0, np.ones(4), np.ones(4), np.array([50.0, 50.0, 50.0]))
    fresh = controller.torque(wild, theta, dtheta, t=0.0)
    stale = controller.torque(wild, theta, dtheta, t=controller.timeout * 1.01)
    pd_gravity = (
        controller.gravity_torque(theta)
        - controller.k1 * (theta - controller.theta_d)
        - controller.k2 * dtheta
    )
    np.testing.assert_allclose(stale, np.clip(pd_gravity, -controller.limits, controller.limits))
    assert not np.allclose(fresh, stale)  # the k3 term of the wild F̂ acted while fresh


@settings(max_examples=15)
@given(st.lists(st.tuples(corruption, st.floats(-0.5, 0.5)), min_size=20, max_size=40))
def test_hostile_joint_states_through_observer_and_controller_give_safe_torques(
    controller_params, model, controller, events
):
    """Guard → observer → controller, as in the runner and the nodes, under strict floats."""
    guard = make_guard(controller_params)
    observer = Observer(model, controller_params)
    estimate = None
    t = 0.0
    for kind, wiggle in events:
        t += H
        position = THETA0 + 0.01 * wiggle
        velocity: object = np.full(3, wiggle)
        stamp: object = t
        if kind == 'nan_position':
            position = np.array([math.nan, 0.0, 0.0])
        elif kind == 'inf_velocity':
            velocity = [0.0, math.inf, 0.0]
        elif kind == 'backwards':
            stamp = t - 5 * H
        elif kind == 'gap':
            t += 0.5
            stamp = t
        elif kind == 'nan_time':
            stamp = math.nan
        new = feed(
            guard, observer, stamp, list(JOINTS), position, velocity, np.array([100.0, 30.0, 3.0])
        )
        estimate = new if new is not None else estimate
        if estimate is None:
            continue
        admitted = guard.last_time == stamp
        theta = position if admitted else estimate.theta
        tau = controller.torque(estimate, theta, estimate.dtheta, t=t)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= controller.limits)

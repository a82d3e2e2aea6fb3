"""The compiled law (flexbeam_controller.compiled_law) equals Controller.torque to 1e-12."""

import numpy as np
import pytest

from flexbeam_controller import compiled_law
from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams

from .estimates import FakeEstimate

pytest.importorskip('numba')


def make(*overrides: str) -> tuple[Controller, Controller]:
    params = load_parameters(None, list(overrides))
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    return Controller(model, params), Controller(model, params)


def run_both(reference: Controller, twin: Controller, seed: int, steps: int = 300,
             scale: float = 1.0, nonfinite: bool = False,
             jump_back: bool = False) -> tuple[np.ndarray, np.ndarray]:
    # The same random sequence of samples through Controller.torque and the compiled law.
    torque = compiled_law.compiled_torque()
    law, gain = compiled_law.law_constants(twin)
    state = compiled_law.law_state(twin)
    rng = np.random.default_rng(seed)
    n = reference.model.n_modes
    ours, theirs = np.empty((steps, 3)), np.empty((steps, 3))
    out = np.empty(3)
    t = 0.0
    for k in range(steps):
        t = t - 0.05 if jump_back and k == steps // 2 else t + 1e-3
        theta = reference.theta_d + rng.normal(scale=0.5 * scale, size=3)
        dtheta = rng.normal(scale=2.0 * scale, size=3)
        q = rng.normal(scale=1e-3 * scale, size=n)
        dq = rng.normal(scale=1e-1 * scale, size=n)
        load = rng.normal(scale=3.0 * scale, size=3)
        if nonfinite and k % 7 == 3:
            load[k % 3] = np.nan
        if nonfinite and k % 11 == 5:
            dq[0] = np.inf
        # The watchdog: now and then an estimate older than controller.timeout.
        estimate_t = t - (1.0 if k % 13 == 6 else 0.0)
        theirs[k] = reference.torque(FakeEstimate(estimate_t, q, dq, load), theta, dtheta, t=t)
        torque(law, gain, state, theta, dtheta, q, dq, load, estimate_t, t, out)
        ours[k] = out
    compiled_law.store_law_state(twin, state)
    return ours, theirs


def assert_close(ours: np.ndarray, theirs: np.ndarray) -> None:
    """Equal to 1e-12 of the largest value (the compiled and numpy arithmetic may differ)."""
    np.testing.assert_allclose(ours, theirs, rtol=1e-12,
                               atol=1e-12 * np.abs(theirs[np.isfinite(theirs)]).max())


def assert_same_state(reference: Controller, twin: Controller) -> None:
    assert twin.saturation_count == reference.saturation_count
    assert twin.nonfinite_count == reference.nonfinite_count
    assert_close(compiled_law.law_state(twin), compiled_law.law_state(reference))


@pytest.mark.parametrize('overrides', [
    [],
    ['controller.k3_form:=componentwise'],
    ['controller.variant:=damping'],
    ['controller.variant:=damping', 'controller.damping.washout_hz:=0.0'],
    ['controller.variant:=damping', 'controller.k3_form:=componentwise',
     'controller.k3_filter_hz:=20.0'],
])
def test_compiled_law_equals_controller_torque(overrides: list[str]) -> None:
    reference, twin = make(*overrides)
    assert compiled_law.supports(twin)
    ours, theirs = run_both(reference, twin, seed=len(overrides))
    assert_close(ours, theirs)
    assert_same_state(reference, twin)


def test_saturation_nonfinite_watchdog_and_restart() -> None:
    # Large states saturate; NaN/inf in F̂ or q̂̇ take the fallbacks; the time jumps back once
    # (filter and washout restart); every counter and state as in Controller.torque.
    reference, twin = make('controller.variant:=damping',
                           'controller.torque_limits:=[5.0, 4.0, 3.0]')
    ours, theirs = run_both(reference, twin, seed=7, scale=4.0, nonfinite=True, jump_back=True)
    assert_close(ours, theirs)
    assert reference.saturation_count > 0
    assert reference.nonfinite_count > 0
    assert_same_state(reference, twin)


def test_nonfinite_angle_gives_zero_torque() -> None:
    reference, twin = make()
    torque = compiled_law.compiled_torque()
    law, gain = compiled_law.law_constants(twin)
    state = compiled_law.law_state(twin)
    n = reference.model.n_modes
    theta = np.array([np.nan, 0.1, 0.2])
    estimate = FakeEstimate(0.0, np.zeros(n), np.zeros(n), np.ones(3))
    expected = reference.torque(estimate, theta, np.zeros(3), t=0.0)
    out = np.empty(3)
    torque(law, gain, state, theta, np.zeros(3), estimate.q, estimate.dq, estimate.joint_load,
           0.0, 0.0, out)
    assert_close(out, expected)
    compiled_law.store_law_state(twin, state)
    assert_same_state(reference, twin)


@pytest.mark.parametrize('overrides', [
    ['controller.gravity:=matched'],
    ['controller.k3_filter_hz:=0.0'],
    ['model.preset:=physical', 'controller.variant:=damping'],
])
def test_unsupported_configurations(overrides: list[str]) -> None:
    _, twin = make(*overrides)
    assert not compiled_law.supports(twin)

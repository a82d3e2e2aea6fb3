"""Error-system poles, `flexbeam observer-poles`, and the injected design's guarantee."""

import dataclasses
import itertools
import json
import math

import numpy as np
from observer_scenario import parameters
import pytest

from flexbeam_bringup.cli import main
from flexbeam_observer.injection_design import design_injection_gain
from flexbeam_observer.observer import Observer, ObserverConfig
from flexbeam_sim.model import ArmBeamModel, ModelParams


@pytest.fixture(scope='module')
def model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams.from_parameters(parameters(), scope='observer'))


def _poles_json(capsys: pytest.CaptureFixture[str], *overrides: str) -> dict:
    args = ['observer-poles', '--json']
    for item in overrides:
        args += ['-p', item]
    assert main(args) == 0
    return json.loads(capsys.readouterr().out)


def test_error_poles_are_those_of_the_mechanical_error_system(model: ArmBeamModel) -> None:
    # At rest (θ̇ = 0) eqs. 26-30 discretised read M(θd) ẅ + diag(kd, 0) ẇ + diag(kp, K) w = 0
    # with the full (Lagrangian) mass matrix M: the poles are the roots of
    # det(M s² + D s + K) = 0, computed here from the model's mass matrix alone.
    observer = Observer(model, parameters())
    theta_d = observer.config.design_positions
    n = model.n_dof
    mass = model.mass_matrix(theta_d, np.zeros(model.n_modes))
    stiffness = np.diag(np.concatenate((observer.config.kp, model.K)))
    damping = np.diag(np.concatenate((observer.config.kd, np.zeros(model.n_modes))))
    inverse = np.linalg.inv(mass)
    companion = np.block([[np.zeros((n, n)), np.eye(n)],
                          [-inverse @ stiffness, -inverse @ damping]])
    expected = np.sort_complex(np.linalg.eigvals(companion))
    mine = np.sort_complex(observer.error_poles().poles)
    np.testing.assert_allclose(mine, expected, rtol=1e-8, atol=1e-8)


def test_observer_poles_json(capsys: pytest.CaptureFixture[str]) -> None:
    report = _poles_json(capsys)
    assert report['variant'] == 'paper'
    assert len(report['poles']) == 2 * (3 + 8)
    assert all(len(pair) == 2 for pair in report['poles'])
    rate = report['slowest_decay_rate']
    # Slowest: beam mode 8 (≈ 3.5e3 rad/s) decays at 0.131 1/s; 1 % after ln 100 / rate.
    assert rate == pytest.approx(0.1309, abs=1e-3)
    assert report['time_to_1pct'] == pytest.approx(math.log(100.0) / rate)
    assert -max(re for re, _ in report['poles']) == pytest.approx(rate)
    assert report['variants']['injected']['slowest_decay_rate'] > 1.0


def test_printed_sign_poles(capsys: pytest.CaptureFixture[str]) -> None:
    # Model notes 11 #12: +179.36, +7.32, +2.70 1/s and unstable beam pairs.
    report = _poles_json(capsys, 'observer.injection_sign:=printed')
    real_unstable = sorted((re for re, im in report['poles'] if im == 0.0 and re > 0.0),
                           reverse=True)
    assert real_unstable == pytest.approx([179.36, 7.316, 2.697], abs=0.01)
    assert report['slowest_decay_rate'] < 0.0
    assert report['time_to_1pct'] is None


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['observer-poles', '-p', 'observer.variant:=injected']) == 0
    text = capsys.readouterr().out
    assert 'variant injected' in text
    assert 'time to 1 %' in text


@pytest.mark.parametrize('decay_rate', [0.5, 2.0, 4.0])
def test_injected_design_guarantees_its_decay_rate(model: ArmBeamModel,
                                                   decay_rate: float) -> None:
    # Every pole of the injected error system lies left of −α, beam mode 8 included.
    config = ObserverConfig.from_parameters(parameters('observer.variant:=injected'))
    config = dataclasses.replace(config, injected_decay_rate=decay_rate)
    poles = Observer(model, config).error_poles()
    assert poles.slowest_decay_rate > decay_rate
    paper = Observer(model, parameters()).error_poles()
    assert poles.slowest_decay_rate > paper.slowest_decay_rate


def test_design_on_a_damped_oscillator() -> None:
    # ẍ = −x (undamped), y = x: the LQE gain with α = 1 puts both poles left of −1.
    a = np.array([[0.0, 1.0], [-1.0, 0.0]])
    h = np.array([[1.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    gain = design_injection_gain(a, h, b, decay_rate=1.0, measurement_weight=1e-2)
    assert np.linalg.eigvals(a - gain @ h).real.max() < -1.0


def test_design_fails_for_an_unobservable_mode() -> None:
    # A mode that y does not see and that decays slower than α cannot be moved.
    a = np.diag([-0.5, -3.0])
    h = np.array([[0.0, 1.0]])
    with pytest.raises(ValueError, match='decay rate'):
        design_injection_gain(a, h, np.eye(2), decay_rate=1.0, measurement_weight=1.0)


def test_slowest_rate_falls_with_the_modes() -> None:
    # Asymptotic, not exponential, convergence: the slowest error pole is the top beam mode's
    # and its decay rate falls with N (0.71 1/s at N = 2 and 4, where the joint pole −0.713 is
    # the slowest; 0.131 at 8, 0.044 at 12, 0.021 at 16). The injected design keeps > α = 1.
    rates, injected = [], []
    for modes in (4, 8, 12, 16):
        params = parameters(f'observer.beam.modes:={modes}')
        model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
        rates.append(Observer(model, params).error_poles().slowest_decay_rate)
        params = parameters(f'observer.beam.modes:={modes}', 'observer.variant:=injected')
        injected.append(Observer(model, params).error_poles().slowest_decay_rate)
    assert all(a > b for a, b in itertools.pairwise(rates)), rates
    assert rates[-1] < 0.2 * rates[1]
    assert min(injected) > 1.0

"""Closed-loop poles about θd: analytical limits, k3 invariance, sampling, damping variant."""

import numpy as np
import pytest

from flexbeam_controller.cli import closed_loop_report
from flexbeam_controller.controller import Controller, design_beam_gain
from flexbeam_controller.design.beam_gains import observed_loop_map, observed_loop_state
from flexbeam_controller.design.poles import (
    closed_loop_poles,
    initial_deviation,
    loop_response,
    sampled_closed_loop_poles,
    sampled_loop_map,
    settling_time,
)
from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams


def setup(*overrides: str) -> tuple[ArmBeamModel, Controller]:
    params = load_parameters(None, list(overrides))
    model = ArmBeamModel(ModelParams.from_parameters(params))
    return model, Controller(model, params)


def mode_poles(poles: np.ndarray) -> np.ndarray:
    upper = poles[poles.imag > 5.0]
    return upper[np.argsort(upper.imag)]


def test_pd_loop_is_stable_and_k3_drops_out() -> None:
    model, paper = setup()
    _, no_k3 = setup('controller.k3:=[0.0, 0.0, 0.0]')
    poles = closed_loop_poles(model, paper)
    assert poles.size == 2 * model.n_dof
    assert np.all(poles.real < 0.0)
    # ‖F̂‖² k3 ė is third order about the rest state: identical linearisation.
    np.testing.assert_allclose(poles, closed_loop_poles(model, no_k3), rtol=0, atol=1e-6)


def test_rigid_limit_matches_the_rigid_arm() -> None:
    # EI → ∞: the beam becomes a rigid body and the slow poles tend to those of
    # M_θθ(θd) ë + k2 ė + k1 e = 0, M_θθ the Lagrangian mass block with q = 0 (notes 5.1).
    # At EI = 2·10⁴ N m² the first beam mode is at ≈ 7.9·10² rad/s, so the error is
    # O((ω_rigid/ω_beam)²) ≈ (64/790)² ≈ 7e-3 for the fastest rigid pole. (Much stiffer
    # beams make A so badly scaled that the eigenvalues lose more than they gain.)
    model, ctl = setup('beam.flexural_rigidity:=2.0e4', 'beam.modes:=4')
    m_tt = model.mass_matrix(ctl.theta_d, np.zeros(model.n_modes))[:3, :3]
    a = np.block([[np.zeros((3, 3)), np.eye(3)],
                  [-np.linalg.solve(m_tt, np.diag(ctl.k1)), -np.linalg.solve(m_tt,
                                                                            np.diag(ctl.k2))]])
    rigid = np.sort_complex(np.linalg.eigvals(a))
    poles = closed_loop_poles(model, ctl)
    slow = np.sort_complex(poles[np.abs(poles) < 3e2])
    np.testing.assert_allclose(slow, rigid, rtol=1e-2)


def test_sampled_poles_tend_to_the_continuous_ones() -> None:
    # ZOH + one period of delay: the low poles move by O(h) as h → 0.
    model, ctl = setup('beam.modes:=2')
    continuous = mode_poles(closed_loop_poles(model, ctl))
    errors = []
    for rate in (1e3, 1e4):
        sampled = mode_poles(sampled_closed_loop_poles(model, ctl, rate))
        errors.append(np.max(np.abs(sampled[:2] - continuous[:2])))
    assert errors[1] < errors[0] / 5.0
    assert errors[1] < 0.2


def test_delay_destabilises_high_modes_at_1khz() -> None:
    # Model notes have no delay; with it, the PD's derivative action pumps energy into the
    # beam modes near 1.3·10³ and 1.9·10³ rad/s (+0.34 1/s at N = 8): a finding, stated here.
    model, ctl = setup()
    sampled = sampled_closed_loop_poles(model, ctl, 1000.0)
    assert 0.2 < sampled[0].real < 0.5
    assert np.all(closed_loop_poles(model, ctl).real < 0.0)


def test_damping_variant_moves_the_first_mode_left() -> None:
    model, pd = setup('controller.k3:=[0.0, 0.0, 0.0]')
    _, damped = setup('controller.variant:=damping', 'controller.k3:=[0.0, 0.0, 0.0]')
    first_pd = mode_poles(closed_loop_poles(model, pd))[0]
    first_damped = mode_poles(closed_loop_poles(model, damped))[0]
    assert first_damped.real < 1.5 * first_pd.real  # at least 50 % faster decay
    # and the linearised sampled loop settles below 1 mm faster
    theta0 = np.array([2.2, 1.7, 0.2])
    tip_pd, tip_damped = (_linear_tip(model, ctl, theta0) for ctl in (pd, damped))
    assert settling_time(tip_damped, 1000.0) < settling_time(tip_pd, 1000.0)


def _linear_tip(model, ctl, theta0):
    # |u(t_k, l)| of the linearised sampled loop from θ(0), 3 s at 1 kHz.
    zmap = sampled_loop_map(model, ctl, 1000.0)
    z0 = np.zeros(zmap.shape[0])
    z0[:2 * model.n_dof + 3] = initial_deviation(model, ctl, theta0, None)
    return loop_response(model, zmap, z0, 3000)[0]


@pytest.mark.parametrize('variant', ['paper', 'damping'])
def test_report_lists_both_pole_sets(variant: str) -> None:
    report = closed_loop_report(load_parameters(None, [f'controller.variant:={variant}']))
    washout = 3 if variant == 'damping' else 0  # the default damping law's washout state
    assert len(report['closed_loop_poles']) == 22 + washout
    assert len(report['sampled_closed_loop_poles']) == 25 + washout  # + the held torque
    assert report['variant'] == variant


def test_flexbeam_modes_reports_closed_loop_poles(capsys: pytest.CaptureFixture[str]) -> None:
    # The controller registers its extension with flexbeam_sim.cli.MODES_EXTENSIONS when the
    # dispatcher is built; `flexbeam modes --json` then carries the same poles.
    import json

    from flexbeam_bringup.cli import main

    assert main(['modes', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    expected = closed_loop_report(load_parameters(None, []))['closed_loop_poles']
    np.testing.assert_allclose(report['closed_loop_poles'], expected, rtol=1e-12)
    assert main(['modes']) == 0
    assert 'closed-loop poles about θd' in capsys.readouterr().out


def test_beam_gain_is_laid_out_mode_by_mode() -> None:
    params = load_parameters(None, ['controller.damping.modes:=2',
                                    'controller.damping.position_gains:=[1, 2, 3, 4, 5, 6]',
                                    'controller.damping.velocity_gains:=[7, 8, 9, 10, 11, 12]'])
    model = ArmBeamModel(ModelParams.from_parameters(params))
    gain = design_beam_gain(model, params)
    n = model.n_modes
    np.testing.assert_array_equal(gain[:, :2], [[1, 4], [2, 5], [3, 6]])
    np.testing.assert_array_equal(gain[:, n:n + 2], [[7, 10], [8, 11], [9, 12]])
    assert not np.any(gain[:, 2:n])
    assert not np.any(gain[:, n + 2:])


@pytest.mark.parametrize('overrides', [
    ['controller.damping.modes:=2'],  # the default lists hold one mode's gains
    ['controller.damping.modes:=9'],  # more than beam.modes = 8
])
def test_beam_gain_rejects_inconsistent_shapes(overrides: list[str]) -> None:
    params = load_parameters(None, ['controller.damping.modes:=1',
                                    'controller.damping.position_gains:=[1, 2, 3]',
                                    'controller.damping.velocity_gains:=[4, 5, 6]', *overrides])
    model = ArmBeamModel(ModelParams.from_parameters(params))
    # A ParameterError: the CLI and the nodes report it in one line (issue 14, item 7).
    with pytest.raises(ParameterError, match=r'parameter controller\.damping'):
        design_beam_gain(model, params)


def test_observed_loop_state_reproduces_the_scenario_start() -> None:
    # The state a nonlinear run is continued from uses the map's conventions: at the start
    # (θ(0), beam at rest, zero torque held, x̂ = x + observer.initial_offset, the washout at
    # rest) it is z(0).
    params = load_parameters(None, ['controller.variant:=damping'])
    model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
    ctl = Controller(model, params)
    zmap, z0 = observed_loop_map(model, params, ctl.beam_gain)
    x = model.state(np.asarray(params['sim.initial_positions']))
    x_hat = x.copy()
    x_hat[:3] += np.asarray(params['observer.initial_offset'])
    z = observed_loop_state(model, ctl.theta_d, x, np.zeros(3), x_hat,
                            ctl.gravity_torque(ctl.theta_d), ctl.washout_state)
    np.testing.assert_allclose(z, z0, rtol=0, atol=1e-15)
    # and the response from it is the map's
    tip, err = loop_response(model, zmap, z0, 500)
    n = model.n_dof
    step = zmap @ z0
    assert err[1] == pytest.approx(np.linalg.norm(step[:3]), rel=1e-9)
    assert tip[1] == pytest.approx(abs(model.tip_deflection(step[3:n])), rel=1e-6, abs=1e-11)


def test_washout_adds_its_poles() -> None:
    # With the washout the continuous and the sampled loop gain three poles each, one of
    # them near −2π f_w (the washout itself, weakly coupled at f_w = 0.3 Hz).
    on = ('controller.variant:=damping', 'controller.k3:=[0.0, 0.0, 0.0]')
    model, ctl = setup(*on, 'controller.damping.washout_hz:=0.3')
    _, plain = setup(*on, 'controller.damping.washout_hz:=0.0')
    assert len(closed_loop_poles(model, ctl)) == len(closed_loop_poles(model, plain)) + 3
    sampled = sampled_closed_loop_poles(model, ctl, 1000.0)
    assert len(sampled) == len(sampled_closed_loop_poles(model, plain, 1000.0)) + 3
    assert np.min(np.abs(sampled - (-2.0 * np.pi * 0.3))) < 0.2

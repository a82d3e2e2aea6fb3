"""Plant stepping, measurement and truth; the `flexbeam modes` command."""

import argparse
import json

import numpy as np
import pytest

from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.blowup import BlowupMonitor, PlantBlowupError
from flexbeam_sim.cli import register
from flexbeam_sim.integrators import SubstepLimitError
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant


@pytest.fixture(scope='module')
def small_model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams(modes=3))


def test_plant_initial_state_and_exact_time(small_model):
    plant = Plant(small_model, rate_hz=1000.0, theta0=(2.2, 1.7, 0.2), tip0=0.01)
    t, theta, dtheta = plant.measurement()
    assert t == 0.0
    np.testing.assert_array_equal(theta, [2.2, 1.7, 0.2])
    np.testing.assert_array_equal(dtheta, 0.0)
    assert plant.truth([1.0]).tip == pytest.approx(0.01, rel=1e-14)
    for _ in range(7):
        plant.step(small_model.G(theta))
    assert plant.t == 7 * 1e-3


def test_plant_step_equals_integrator_and_holds_torque(small_model):
    plant = Plant(small_model, tip0=0.005)
    x0 = plant.state.copy()
    tau = np.array([30.0, 10.0, 2.0])
    plant.step(tau)
    np.testing.assert_array_equal(plant.state, plant.integrator.step(x0, tau))
    np.testing.assert_array_equal(plant.tau, tau)


def test_truth_root_loads_force_summation(small_model):
    plant = Plant(small_model, tip0=0.02)
    tau = small_model.G(plant.state[:3]) + 1.0
    plant.step(tau)
    r = np.linspace(0.0, 1.0, 5)
    truth = plant.truth(r)
    m, x = small_model, plant.state
    n = m.n_dof
    acc = m.accelerations(x[:3], x[3:n], x[n:n + 3], x[n + 3:], tau)
    assert (truth.root_moment, truth.root_shear) == m.root_loads(x, *acc)
    np.testing.assert_allclose(truth.u, m.deflection(x[3:n], r))
    np.testing.assert_allclose(truth.u_dot, m.shape_matrix(r) @ x[n + 3:])
    assert abs(truth.u[0]) < 1e-15
    assert truth.u[-1] == pytest.approx(truth.tip)
    assert truth.energy == pytest.approx(plant.energy())


def test_tip_deflection_and_root_loads_are_those_of_truth(small_model):
    plant = Plant(small_model, tip0=0.02)
    plant.step(small_model.G(plant.state[:3]) + 1.0)
    truth = plant.truth([small_model.l])
    assert plant.tip_deflection() == pytest.approx(truth.tip, rel=1e-14)
    assert plant.tip_deflection() == pytest.approx(small_model.tip_deflection(plant.state[3:6]))
    # Compiled or numpy, the same force summation (eq. 11's accelerations under the held τ).
    np.testing.assert_allclose(plant.root_loads(), (truth.root_moment, truth.root_shear),
                               rtol=1e-12)


def test_state_is_updated_in_place_and_assigned_as_a_copy(small_model):
    plant = Plant(small_model, tip0=0.01)
    live = plant.state
    plant.step(np.zeros(3))
    assert plant.state is live  # no allocation per period: copy the state to keep it
    given = np.zeros(2 * small_model.n_state)[::2]  # strided: the setter copies it
    plant.state = given
    assert plant.state is not given
    assert plant.state.flags.c_contiguous
    with pytest.raises(ValueError, match='state: expected shape'):
        plant.state = np.zeros(3)


def test_plant_monitor_books_the_same_work_as_a_check_per_step(small_model):
    plant = Plant(small_model, tip0=0.01)
    monitor = BlowupMonitor(small_model.energy)
    monitor.start(0.0, plant.state)
    for k in range(30):
        tau = small_model.G(plant.state[:3]) + np.cos(0.3 * k)
        plant.step(tau)
        monitor.check(plant.t, plant.state, tau)
    assert plant.blowup.work == pytest.approx(monitor.work, rel=1e-12, abs=1e-15)


def test_plant_from_parameters():
    params = load_parameters(None, ['sim.rate_hz:=500.0', 'sim.initial_tip_deflection:=0.01',
                                    'sim.initial_positions:=[2.0, 1.5, 0.3]', 'beam.modes:=4'])
    plant = Plant.from_parameters(params)
    assert plant.dt == pytest.approx(2e-3)
    assert plant.model.n_modes == 4
    np.testing.assert_array_equal(plant.measurement()[1], [2.0, 1.5, 0.3])
    assert plant.truth([1.0]).tip == pytest.approx(0.01)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'rate_hz': 0.0}, 'sim.rate_hz must be > 0'),
    ({'theta0': (1.0, 2.0)}, 'sim.initial_positions: expected 3 finite numbers'),
    ({'dtheta0': (0.0, np.nan, 0.0)}, 'sim.initial_velocities: expected 3 finite numbers'),
])
def test_plant_rejects_bad_settings(small_model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plant(small_model, **kwargs)


@pytest.mark.parametrize('overrides', [
    ['beam.length:=0.001'],                               # ω_max ≈ 3.7e9 rad/s
    ['beam.flexural_rigidity:=1e30'],                     # ω_max ≈ 8e17 rad/s
    ['sim.rate_hz:=1.0', 'sim.field_rate_hz:=1.0'],       # 3.7e3 sub-steps per period
])
def test_a_period_of_too_many_substeps_is_refused_at_start(overrides):
    # Each period is one call no signal interrupts: these ran for hours (issue 14, item 4).
    params = load_parameters(None, overrides)
    with pytest.raises(SubstepLimitError, match=r'sim\.max_substeps.*beam\.flexural_rigidity'
                       r'.*beam\.length.*sim\.rate_hz'):
        Plant.from_parameters(params)


def test_the_substep_bound_is_a_parameter():
    params = load_parameters(None, ['sim.rate_hz:=1.0', 'sim.field_rate_hz:=1.0',
                                    'sim.max_substeps:=4000'])
    plant = Plant.from_parameters(params)
    assert 1000 < plant.integrator.substeps <= 4000


def test_plant_rejects_bad_torque(small_model):
    plant = Plant(small_model)
    with pytest.raises(ValueError, match='tau: expected 3 finite numbers'):
        plant.step([1.0, np.inf, 0.0])


def test_plant_stops_on_blowup(small_model):
    plant = Plant(small_model)
    plant.integrator.substeps, plant.integrator.h = 1, 1e-3  # beyond RK4's stability limit
    plant.state[3 + 2] = 1e-3                                # excite the top mode
    def run() -> None:
        for _ in range(1000):
            plant.step(small_model.G(plant.state[:3]))

    with np.errstate(all='ignore'), pytest.raises(PlantBlowupError):
        run()


def parse(argv):
    parser = argparse.ArgumentParser(prog='flexbeam')
    register(parser.add_subparsers())
    return parser.parse_args(argv)


def test_modes_json(capsys):
    args = parse(['modes', '--json', '-p', 'beam.modes:=6'])
    assert args.func(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['modes'] == [1, 2, 3, 4, 5, 6]
    assert {'clamped_hz', 'analytical_hz', 'modes', 'relative_error',
            'coupled_free_hz'} <= set(report)
    np.testing.assert_allclose(report['clamped_hz'][:4], report['analytical_hz'][:4],
                               rtol=1e-4)
    # The free arm stiffens the coupled modes against the locked-arm ones.
    assert all(f > c for f, c in zip(report['coupled_free_hz'], report['clamped_hz'],
                                     strict=True))
    assert report['pose'] == [2.3, 1.8, 0.1]


def test_modes_text_table(capsys, tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    beam:\n      flexural_rigidity: 80.0\n')
    args = parse(['modes', '--params-file', str(params), '--pose', '2.0,1.0,0.5'])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert 'clamped [Hz]' in out
    # EI ×4 doubles every frequency: mode 1 = 2 × 3.5392 Hz.
    assert '7.078331' in out.splitlines()[2]


def test_modes_rejects_bad_pose():
    with pytest.raises(SystemExit):
        parse(['modes', '--pose', '1,2'])


def test_modes_extensions_add_json_key_and_text(capsys, monkeypatch):
    from flexbeam_sim import cli

    monkeypatch.setattr(cli, 'MODES_EXTENSIONS',
                        [lambda params: ('extra', params['beam.modes'], 'extra block')])
    args = parse(['modes', '--json'])
    args.func(args)
    assert json.loads(capsys.readouterr().out)['extra'] == 8
    args = parse(['modes'])
    args.func(args)
    assert capsys.readouterr().out.rstrip().endswith('extra block')

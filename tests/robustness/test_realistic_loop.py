"""The closed loop under realistic.yaml: delay margin of the linearised loop, and runs.

The realistic preset delays τ by three periods in all (the runner's own period, one of
measurement and one of actuation). The linearised, sampled loop about θd (true states,
k1, k2; the k3 term is of third order there) tells how much delay the beam modes stand:
`flexbeam_controller.design.poles.sampled_loop_map` is the one-period map with one period of
delay; further whole periods of delay are a queue of held torques in front of the plant.
"""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from flexbeam_controller.controller import Controller
from flexbeam_controller.design.poles import sampled_loop_map
from flexbeam_msgs_py import topics
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.faults import FaultParams
from flexbeam_sim.model import ArmBeamModel, ModelParams

ROOT = Path(__file__).resolve().parents[2]
REALISTIC = preset_params_file('realistic')
PACKAGES = (
    'flexbeam_msgs_py',
    'flexbeam_sim',
    'flexbeam_observer',
    'flexbeam_controller',
    'flexbeam_bringup',
)


def growth_rate(overrides: list[str], delay: int) -> float:
    """Largest ln|z|·rate [1/s] of the sampled loop with `delay` periods from state to τ."""
    params = load_parameters(None, overrides)
    plant = ArmBeamModel(ModelParams.from_parameters(params))
    controller = Controller(ArmBeamModel(ModelParams.from_parameters(params, 'observer')), params)
    rate = float(params['sim.rate_hz'])
    one = sampled_loop_map(plant, controller, rate)
    ns = one.shape[0] - 3
    a_d, b_d, gain = one[:ns, :ns], one[:ns, ns:], one[ns:, :ns]
    # State [δx_k; τ_k, ..., τ_{k+D-1}]: the torques already on their way to the motors.
    size = ns + 3 * delay
    loop = np.zeros((size, size))
    loop[:ns, :ns] = a_d
    loop[:ns, ns : ns + 3] = b_d
    for j in range(delay - 1):
        loop[ns + 3 * j : ns + 3 * j + 3, ns + 3 * j + 3 : ns + 3 * j + 6] = np.eye(3)
    loop[ns + 3 * (delay - 1) :, :ns] = gain
    return float(np.log(np.max(np.abs(np.linalg.eigvals(loop)))) * rate)


def realistic_delay() -> int:
    faults = FaultParams.from_parameters(load_parameters(REALISTIC, []))
    return 1 + faults.measurement_delay_periods + faults.torque_delay_periods


def test_one_period_map_is_the_controllers_own():
    params = load_parameters(None, [])
    plant = ArmBeamModel(ModelParams.from_parameters(params))
    controller = Controller(plant, params)
    one = sampled_loop_map(plant, controller, 1000.0)
    expected = np.log(np.max(np.abs(np.linalg.eigvals(one)))) * 1000.0
    assert growth_rate([], 1) == pytest.approx(expected, rel=1e-9)


def test_realistic_delay_destabilises_the_undamped_beam_but_not_a_damped_one():
    delay = realistic_delay()
    assert delay == 3
    # The paper's beam has no structural damping: with three periods of delay a beam mode
    # (about 770 rad/s) grows, slowly (e-folding time about 0.65 s).
    assert 0.5 < growth_rate([], delay) < 5.0
    # 0.5 % modal damping (the physical preset's) is enough at three periods, not at four:
    # the realistic preset sits at the delay margin of a lightly damped beam.
    damped = ['beam.damping_ratio:=0.005']
    assert growth_rate(damped, delay) < 0.0
    assert growth_rate(damped, delay + 1) > 0.0


def run_sil(tmp_path: Path, duration: float, *extra: str) -> dict[str, object]:
    env = {
        'PYTHONPATH': ':'.join(str(ROOT / 'src' / p) for p in PACKAGES),
        'PATH': '/usr/bin:/bin',
        'OMP_NUM_THREADS': '1',
        'OPENBLAS_NUM_THREADS': '1',
    }
    summary = tmp_path / 'summary.json'
    command = [
        sys.executable,
        '-m',
        'flexbeam_bringup.cli',
        'sil',
        '--no-progress',
        '--params-file',
        str(REALISTIC),
        '--duration',
        str(duration),
        '--bag',
        str(tmp_path / 'bag'),
        '--summary-json',
        str(summary),
        *extra,
    ]
    done = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(summary.read_text())


def test_a_short_realistic_run_stays_finite_and_drops_samples(tmp_path):
    summary = run_sil(tmp_path, 0.5, '-p', 'beam.modes:=4', '-p', 'faults.drop_probability:=0.02')
    for key in ('final_error_rad', 'observer_error_rad_final', 'max_tip_deflection_m'):
        assert np.isfinite(summary[key])
    assert summary['dropped_samples'] > 0
    assert summary['final_error_rad'] < 0.5


def test_the_default_law_converges_under_config_realistic(tmp_path):
    # Issue 6: noise, delay and drops of realistic.yaml (with its 0.5 % beam damping)
    # on the paper scenario, default law: 10 s end at 2.5e-5 rad (docs/robustness.md); after
    # 3 s the joints are within 1e-2 rad of θd (‖e(0)‖ = 0.17 rad) and nothing saturated.
    summary = run_sil(tmp_path, 3.0)
    assert summary['final_error_rad'] < 1e-2
    assert summary['saturation_count'] == 0
    assert summary['actuator_saturation_count'] == 0
    assert summary['dropped_samples'] > 0


BASE_LAW = ('-p', 'controller.variant:=damping', '-p', 'controller.k3:=[0.0, 0.0, 0.0]')
"""The law of docs/robustness.md's tables (the paper's k3 = 10 diverges without faults too)."""


def tip_envelope(bag: Path, start: float, stop: float) -> float:
    """Return max |u(t, l)| [m] over start ≤ t < stop [s] of the bag's true tip."""
    name = topics.absolute(topics.TRUTH_TIP.name)
    return max(abs(float(msg.point.y)) for _, stamp, msg in BagReader(bag).messages([name])
               if start <= stamp * 1e-9 < stop)


@pytest.mark.slow
def test_realistic_faults_with_a_lightly_damped_beam_converge(tmp_path):
    # docs/robustness.md, row "all: realistic.yaml": 5.4e-5 rad, 9.3e-5 rad, 2.8 µm.
    # realistic.yaml carries the 0.5 % beam damping itself.
    summary = run_sil(tmp_path, 10.0, *BASE_LAW)
    assert summary['final_error_rad'] < 1e-3
    assert summary['observer_error_rad_final'] < 1e-3
    assert summary['final_tip_deflection_m'] < 1e-4
    assert summary['actuator_saturation_count'] == 0
    # After the start the beam's vibration stays at the noise floor (measured ≤ 5.9e-5 m per
    # second from 3 s on); its undamped counterpart below grows past it.
    assert tip_envelope(tmp_path / 'bag', 3.0, 10.0) < 1e-4


@pytest.mark.slow
def test_realistic_faults_destabilise_the_undamped_paper_beam(tmp_path):
    # The growth the linearised loop predicts (three periods of delay,
    # test_realistic_delay_destabilises_the_undamped_beam_but_not_a_damped_one), in the
    # nonlinear run: the tip's envelope grows from 3-4 s to 9-10 s. This was a strict xfail of
    # "converges" that an error just above its bound (1.05e-3 > 1e-3 rad at 10 s) kept
    # failing: it said nothing of the growth. Measured: 3.9e-4 m (3-4 s), 1.1e-2 m (9-10 s),
    # rising every second from 4 s on (≈ 0.56/s).
    run_sil(tmp_path, 10.0, *BASE_LAW, '-p', 'beam.damping_ratio:=0.0')
    bag = tmp_path / 'bag'
    assert tip_envelope(bag, 9.0, 10.0) > 10.0 * tip_envelope(bag, 3.0, 4.0)

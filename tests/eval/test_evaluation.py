"""Offline evaluation on a `flexbeam sil` bag: the same Observer, the same inputs, the same
estimates; bag variants (joint order, extra joint, no velocity, sqlite3, bare .mcap)."""

from dataclasses import replace
import json
from pathlib import Path
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from flexbeam_bringup.eval_cli import eval_parameters, stored_parameters
from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_observer.bag_series import OFFLINE_PREFIX, parse_remaps, read_bag
from flexbeam_observer.evaluation import (
    Evaluation,
    evaluate,
    format_table,
    run_observer,
    torque_inputs,
)
from flexbeam_observer.observer import Observer
from flexbeam_observer.series import RunSeries
from flexbeam_sim.model import ArmBeamModel, ModelParams

from .bags import rewrite_bag

JOINTS = ('joint1', 'joint2', 'joint3')


def _evaluate(bag: Path) -> Evaluation:
    contents = read_bag(bag)
    params = eval_parameters(stored_parameters(bag), None, ())
    return evaluate(contents.series, params, restarts=contents.restarts)


@pytest.fixture(scope='module')
def short_eval(short_bag: Path) -> Evaluation:
    return _evaluate(short_bag)


def test_offline_estimates_equal_the_online_ones(short_bag: Path, short_eval: Evaluation) -> None:
    online = read_bag(short_bag).series
    offline = short_eval.series
    assert online.estimate_joints is not None
    assert offline.estimate_joints is not None
    # The same Observer class on the same decoded inputs: equal to round-off (1e-9 asked).
    np.testing.assert_allclose(
        offline.estimate_joints.position, online.estimate_joints.position, rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(
        offline.estimate_joints.velocity, online.estimate_joints.velocity, rtol=0, atol=1e-9
    )
    assert online.estimate_beam is not None
    assert offline.estimate_beam is not None
    np.testing.assert_array_equal(offline.estimate_beam.t, online.estimate_beam.t)
    np.testing.assert_allclose(offline.estimate_beam.u, online.estimate_beam.u, rtol=0, atol=1e-9)
    assert set(short_eval.online_difference) >= {'θ̂ [rad]', 'û(t,r) [m]', "EI û'''(t,0) [N]"}
    assert max(short_eval.online_difference.values()) <= 1e-9


def test_beam_estimates_are_the_per_sample_products_bit_for_bit(
    short_bag: Path, short_eval: Evaluation
) -> None:
    # run_observer forms û = Φ(r) q̂, ∂û/∂t and û(t,l) for every field row at once; they must
    # be the numbers of Estimate.deflection / .tip_deflection (what the runner records), from
    # one Observer.update per sample.
    contents = read_bag(short_bag)
    params = eval_parameters(stored_parameters(short_bag), None, ())
    joints, beam = contents.series.joints, short_eval.series.estimate_beam
    assert beam is not None
    assert short_eval.series.estimate_tip is not None
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    observer = Observer(model, params)
    torque = torque_inputs(contents.series, str(params['observer.torque_source']))
    assert joints.velocity is not None
    estimates = {
        float(t): observer.update(t, theta, dtheta, tau)
        for t, theta, dtheta, tau in zip(
            joints.t, joints.position, joints.velocity, torque, strict=True
        )
    }
    at_fields = [estimates[float(t)] for t in beam.t]
    np.testing.assert_array_equal(beam.u, [e.deflection(beam.r) for e in at_fields])
    np.testing.assert_array_equal(beam.u_dot, [e.deflection_rate(beam.r) for e in at_fields])
    np.testing.assert_array_equal(
        short_eval.series.estimate_tip.values, [e.tip_deflection for e in at_fields]
    )


def test_metrics_cover_every_quantity(short_eval: Evaluation) -> None:
    names = [m.name for m in short_eval.metrics]
    assert names == ['θ̃ = θ̂ − θ', 'dθ̃/dt', 'ũ(t,l)', "EI ũ''(t,0)", "EI ũ'''(t,0)", '‖ũ(t,·)‖/√l']
    assert short_eval.reference == 'simulator'
    theta = short_eval.metrics[0]
    # The observer starts 0.05 rad off on each joint: |θ̃(0)| = 0.05·√3.
    assert theta.initial == pytest.approx(0.05 * np.sqrt(3.0), rel=1e-9)


def _reorder_with_extra_joint(topic: str, msg: Any) -> tuple[str, Any]:
    if topic != '/joint_states':
        return topic, msg
    s = conversions.joint_state_arrays(msg, JOINTS)

    def spread(values: np.ndarray | None) -> np.ndarray | None:
        return None if values is None else np.array([values[2], 0.25, values[0], values[1]])

    names = ['joint3', 'wrist_camera', 'joint1', 'joint2']
    return topic, conversions.joint_state_msg(
        s.t, names, spread(s.position), spread(s.velocity), spread(s.effort)
    )


def _no_velocity(topic: str, msg: Any) -> tuple[str, Any]:
    if topic != '/joint_states':
        return topic, msg
    s = conversions.joint_state_arrays(msg, JOINTS)
    return topic, conversions.joint_state_msg(s.t, JOINTS, s.position, None, s.effort)


def _same_estimates(a: RunSeries, b: RunSeries) -> None:
    assert a.estimate_joints is not None
    assert b.estimate_joints is not None
    np.testing.assert_array_equal(a.estimate_joints.position, b.estimate_joints.position)
    assert a.estimate_beam is not None
    assert b.estimate_beam is not None
    np.testing.assert_array_equal(a.estimate_beam.u, b.estimate_beam.u)


def test_joints_in_another_order_plus_an_extra_joint(
    short_bag: Path, short_eval: Evaluation, tmp_path: Path
) -> None:
    bag = rewrite_bag(short_bag, tmp_path / 'reordered', _reorder_with_extra_joint)
    _same_estimates(_evaluate(bag).series, short_eval.series)


def test_sqlite3_bag_and_bare_mcap(
    short_bag: Path, short_eval: Evaluation, tmp_path: Path
) -> None:
    sqlite = rewrite_bag(short_bag, tmp_path / 'sqlite', storage='sqlite3')
    _same_estimates(_evaluate(sqlite).series, short_eval.series)
    (mcap,) = short_bag.glob('*.mcap')
    # A bare .mcap has no metadata.yaml, hence no stored parameters: schema defaults, which
    # are the paper scenario's.
    bare = read_bag(mcap)
    offline = run_observer(bare.series, eval_parameters(None, None, ()))
    _same_estimates(offline, short_eval.series)


def test_empty_velocity_fields(short_bag: Path, short_eval: Evaluation, tmp_path: Path) -> None:
    bag = rewrite_bag(short_bag, tmp_path / 'novel', _no_velocity)
    evaluation = _evaluate(bag)
    assert evaluation.velocity_estimated
    assert evaluation.series.joints.velocity is None
    names = [m.name for m in evaluation.metrics]
    assert 'dθ̃/dt' not in names  # nothing measured to compare the rate with
    assert all(np.isfinite(m.rms) for m in evaluation.metrics)
    # The estimated-velocity observer differs from the measured-velocity one, but tracks it.
    ref = short_eval.series.estimate_joints
    got = evaluation.series.estimate_joints
    assert ref is not None
    assert got is not None
    assert np.max(np.abs(got.position - ref.position)) < 0.05


def test_command_torque_source_gives_the_same_estimates(
    short_bag: Path, short_eval: Evaluation
) -> None:
    # In flexbeam sil the command stamped t_{k-1} is the effort the plant holds from t_k on.
    contents = read_bag(short_bag)
    params = eval_parameters(
        stored_parameters(short_bag), None, ['observer.torque_source:=command']
    )
    offline = run_observer(contents.series, params)
    _same_estimates(offline, short_eval.series)


def test_cli_writes_table_json_plots_and_output_bag(short_bag: Path, tmp_path: Path) -> None:
    out_bag, figs, report = tmp_path / 'with_offline', tmp_path / 'figs', tmp_path / 'm.json'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'flexbeam_bringup.cli',
            'eval',
            str(short_bag),
            '--json',
            str(report),
            '--plots',
            str(figs),
            '--output-bag',
            str(out_bag),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert 'ũ(t,l)' in result.stdout
    assert 'stores no parameters' not in result.stderr
    data = json.loads(report.read_text(encoding='utf-8'))
    assert data['reference'] == 'simulator'
    assert data['parameters_from_bag'] is True
    assert set(data['metrics']) >= {'θ̃ = θ̂ − θ', '‖ũ(t,·)‖/√l'}
    assert max(data['online_offline_max_difference'].values()) <= 1e-9
    pngs = sorted(figs.glob('*.png'))
    assert len(pngs) == 7
    assert all(p.stat().st_size > 5000 for p in pngs)
    with BagReader(out_bag) as copy, BagReader(short_bag) as original:
        assert copy.custom_data == original.custom_data  # the run's parameters go along
        assert 'flexbeam.parameters' in copy.custom_data
        counts, before = copy.message_counts, original.message_counts
        for topic, n in before.items():
            assert counts[topic] == n
        assert counts[OFFLINE_PREFIX + 'joint_states'] == before['/joint_states']
        assert counts[OFFLINE_PREFIX + 'beam'] == before['/flexbeam/truth/beam']
    offline = read_bag(
        out_bag, remaps={'/flexbeam/estimate/joint_states': OFFLINE_PREFIX + 'joint_states'}
    ).series
    online = read_bag(short_bag).series
    assert offline.estimate_joints is not None
    assert online.estimate_joints is not None
    np.testing.assert_allclose(
        offline.estimate_joints.position, online.estimate_joints.position, rtol=0, atol=1e-9
    )


def test_sweep_rows_in_two_processes(short_bag: Path, short_eval: Evaluation) -> None:
    import functools

    from flexbeam_bringup.eval_cli import _setting_parameters
    from flexbeam_observer.sweep import run_sweep

    series = replace(read_bag(short_bag).series)
    build = functools.partial(_setting_parameters, stored_parameters(short_bag), None, ())
    rows = run_sweep(
        series, build, [('observer.kp:=[22, 17, 8]',), ('observer.kp:=[44, 34, 16]',)], workers=2
    )
    assert [r.setting for r in rows] == [
        ('observer.kp:=[22, 17, 8]',),
        ('observer.kp:=[44, 34, 16]',),
    ]
    # The paper's kp reproduces the plain evaluation; doubling it changes the errors.
    assert rows[0].metrics == short_eval.metrics
    assert rows[1].metrics[0].rms != rows[0].metrics[0].rms


def test_bag_without_reference_gives_residuals(short_bag: Path, tmp_path: Path) -> None:
    bag = rewrite_bag(
        short_bag, tmp_path / 'robot', lambda t, m: None if t.startswith('/flexbeam/') else (t, m)
    )
    evaluation = _evaluate(bag)
    assert evaluation.reference == 'none'
    assert [m.name for m in evaluation.metrics] == ['θ̃ = θ̂ − θ', 'dθ̃/dt']
    assert 'measurement residuals' in format_table(evaluation)
    # The estimates still cover the beam (û at the default sample points, every joint sample).
    assert evaluation.series.estimate_beam is not None
    assert evaluation.series.estimate_beam.u.shape == (evaluation.series.joints.t.size, 21)


def test_wrist_force_torque_sensor_as_the_only_reference(short_bag: Path, tmp_path: Path) -> None:
    # A real F/T sensor publishes WrenchStamped; remapped onto the truth wrench topic.
    def sensor_only(topic: str, msg: Any) -> tuple[str, Any] | None:
        if topic == '/flexbeam/truth/root_wrench':
            return '/wrist_ft/wrench', msg
        return None if topic.startswith('/flexbeam/') else (topic, msg)

    bag = rewrite_bag(short_bag, tmp_path / 'ft', sensor_only)
    contents = read_bag(bag, remaps=parse_remaps(['flexbeam/truth/root_wrench:=/wrist_ft/wrench']))
    evaluation = evaluate(contents.series, eval_parameters(stored_parameters(bag), None, ()))
    assert evaluation.reference == 'force/torque sensor'
    assert [m.name for m in evaluation.metrics] == [
        'θ̃ = θ̂ − θ',
        'dθ̃/dt',
        "EI ũ''(t,0)",
        "EI ũ'''(t,0)",
    ]


@pytest.mark.slow
def test_offline_equals_online_over_the_whole_paper_bag(paper_bag: Path) -> None:
    # The full 10 s (10 001 samples): about 10 s of CPU with one BLAS thread.
    evaluation = _evaluate(paper_bag)
    assert len(evaluation.online_difference) == 7
    assert max(evaluation.online_difference.values()) <= 1e-9


def test_a_gap_in_the_joint_states_restarts_the_observer(short_bag: Path, tmp_path: Path) -> None:
    # 30 missing periods (more than input.gap_periods = 20): the node would restart there.
    def gap(topic: str, msg: Any) -> tuple[str, Any] | None:
        if topic == '/joint_states':
            t = conversions.stamp_to_seconds(msg.header.stamp)
            if 0.05 < t <= 0.08:  # flexbeam sil stamps start at t = 0
                return None
        return topic, msg

    bag = rewrite_bag(short_bag, tmp_path / 'gap', gap)
    contents = read_bag(bag)
    assert len(contents.restarts) == 1
    k = contents.restarts[0]
    evaluation = evaluate(
        contents.series,
        eval_parameters(stored_parameters(bag), None, ()),
        restarts=contents.restarts,
    )
    estimate = evaluation.series.estimate_joints
    assert estimate is not None
    # At the restart the estimate is the measurement (no initial offset), and stays finite.
    np.testing.assert_array_equal(estimate.position[k], contents.series.joints.position[k])
    assert np.all(np.isfinite(estimate.position))


def test_faulty_measurement_compared_with_the_recorded_truth(tmp_path: Path) -> None:
    # Noise and lost samples: /joint_states is what the sensors deliver, and flexbeam sil
    # records /flexbeam/truth/joint_states as well; θ̃ is then taken against the truth.
    bag = tmp_path / 'noisy'
    subprocess.run(
        [
            sys.executable,
            '-m',
            'flexbeam_bringup.cli',
            'sil',
            '--duration',
            '0.2',
            '--bag',
            str(bag),
            '--no-progress',
            '-p',
            'faults.position_noise_std:=[0.001, 0.001, 0.001]',
            '-p',
            'faults.drop_probability:=0.05',
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    evaluation = _evaluate(bag)
    series = evaluation.series
    assert series.truth_joints is not None
    assert series.truth_joints.t.size > series.joints.t.size  # samples were lost
    assert max(evaluation.online_difference.values()) <= 1e-9
    theta = evaluation.metrics[0]
    assert theta.samples == series.truth_joints.t.size
    # At t = 0 the estimate is the noisy measurement + 0.05 rad: the truth differs by the noise.
    assert theta.initial != pytest.approx(0.05 * np.sqrt(3.0), abs=1e-6)
    assert theta.initial == pytest.approx(0.05 * np.sqrt(3.0), abs=0.01)


def test_target_from_the_stored_parameters(short_bag: Path) -> None:
    # flexbeam sil stores its parameters; θd (controller.target_positions) is drawn in Fig. 2.
    np.testing.assert_array_equal(read_bag(short_bag).series.target, [2.3, 1.8, 0.1])

"""Bag -> arrays (flexbeam_observer.bag_series) on bags written through the contract."""

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.errors import BagError
from flexbeam_observer.bag_series import parse_remaps, read_bag

from .bags import rewrite_bag, write_series_bag
from .synthetic import synthetic_run


@pytest.fixture(scope='module')
def run_and_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    run = synthetic_run(duration=0.5)
    return run, write_series_bag(run, tmp_path_factory.mktemp('bag') / 'run')


def _reorder_with_extra_joint(topic: str, msg: Any) -> tuple[str, Any]:
    if topic != '/joint_states':
        return topic, msg
    sample = conversions.joint_state_arrays(msg, ('joint1', 'joint2', 'joint3'))
    names = ['joint3', 'gripper', 'joint1', 'joint2']

    def spread(values: np.ndarray | None) -> np.ndarray | None:
        return None if values is None else np.concatenate([[values[2]], [0.7], values[:2]])

    return topic, conversions.joint_state_msg(
        sample.t, names, spread(sample.position), spread(sample.velocity), spread(sample.effort)
    )


def _no_velocity(topic: str, msg: Any) -> tuple[str, Any]:
    if topic != '/joint_states':
        return topic, msg
    sample = conversions.joint_state_arrays(msg, ('joint1', 'joint2', 'joint3'))
    return topic, conversions.joint_state_msg(
        sample.t, ('joint1', 'joint2', 'joint3'), sample.position, None, sample.effort
    )


def _one_without(k_effort: int, k_velocity: int) -> Any:
    # Sample k_effort loses its effort, sample k_velocity its velocity (a driver's glitch).
    seen = {'k': -1}

    def transform(topic: str, msg: Any) -> tuple[str, Any]:
        if topic != '/joint_states':
            return topic, msg
        seen['k'] += 1
        sample = conversions.joint_state_arrays(msg, ('joint1', 'joint2', 'joint3'))
        return topic, conversions.joint_state_msg(
            sample.t, ('joint1', 'joint2', 'joint3'), sample.position,
            None if seen['k'] == k_velocity else sample.velocity,
            None if seen['k'] == k_effort else sample.effort,
        )

    return transform


def test_one_sample_without_effort_or_velocity_is_dropped_and_counted(
    run_and_bag: tuple[Any, Path], tmp_path: Path
) -> None:
    run, bag = run_and_bag
    damaged = rewrite_bag(bag, tmp_path / 'glitch', _one_without(7, 11))
    contents = read_bag(damaged)
    joints = contents.series.joints
    keep = np.ones(run.joints.t.size, dtype=bool)
    keep[[7, 11]] = False
    assert contents.dropped['malformed'] == 2
    assert sum(contents.dropped.values()) == 2
    assert joints.effort is not None  # so eval with torque_source effort runs
    assert joints.velocity is not None  # the measured velocities are all kept
    np.testing.assert_array_equal(joints.position, run.joints.position[keep])
    np.testing.assert_array_equal(joints.velocity, run.joints.velocity[keep])
    np.testing.assert_array_equal(joints.effort, run.joints.effort[keep])


def test_every_contract_topic_reads_back(run_and_bag: tuple[Any, Path]) -> None:
    run, bag = run_and_bag
    contents = read_bag(bag)
    s = contents.series
    np.testing.assert_array_equal(s.joints.position, run.joints.position)
    np.testing.assert_array_equal(s.joints.velocity, run.joints.velocity)
    np.testing.assert_allclose(s.joints.t, run.joints.t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.truth_beam.u, run.truth_beam.u)
    np.testing.assert_array_equal(s.estimate_wrench.shear, run.estimate_wrench.shear)
    np.testing.assert_array_equal(s.command.values, run.command.values)
    assert contents.restarts == ()
    assert sum(contents.dropped.values()) == 0
    assert s.target is None  # no parameters stored in this bag


def test_joints_in_another_order_with_an_extra_joint(
    run_and_bag: tuple[Any, Path], tmp_path: Path
) -> None:
    run, bag = run_and_bag
    other = rewrite_bag(bag, tmp_path / 'reordered', _reorder_with_extra_joint)
    s = read_bag(other).series
    np.testing.assert_array_equal(s.joints.position, run.joints.position)
    np.testing.assert_array_equal(s.joints.effort, run.joints.effort)


def test_empty_velocity_fields_read_as_none(run_and_bag: tuple[Any, Path], tmp_path: Path) -> None:
    _, bag = run_and_bag
    s = read_bag(rewrite_bag(bag, tmp_path / 'novel', _no_velocity)).series
    assert s.joints.velocity is None
    assert s.joints.effort is not None


def test_sqlite3_and_bare_mcap(run_and_bag: tuple[Any, Path], tmp_path: Path) -> None:
    run, bag = run_and_bag
    sqlite = rewrite_bag(bag, tmp_path / 'sqlite', storage='sqlite3')
    assert list(sqlite.glob('*.db3'))
    np.testing.assert_array_equal(read_bag(sqlite).series.joints.position, run.joints.position)
    (mcap,) = bag.glob('*.mcap')
    np.testing.assert_array_equal(read_bag(mcap).series.truth_beam.u, run.truth_beam.u)


def test_missing_joint_states_names_the_topic(
    run_and_bag: tuple[Any, Path], tmp_path: Path
) -> None:
    _, bag = run_and_bag
    other = rewrite_bag(
        bag,
        tmp_path / 'nojs',
        lambda topic, msg: None if topic == '/joint_states' else (topic, msg),
    )
    with pytest.raises(BagError, match='no /joint_states topic'):
        read_bag(other)


def test_remapped_topic_is_found(run_and_bag: tuple[Any, Path], tmp_path: Path) -> None:
    run, bag = run_and_bag
    other = rewrite_bag(
        bag,
        tmp_path / 'ns',
        lambda topic, msg: ('/arm/joint_states' if topic == '/joint_states' else topic, msg),
    )
    s = read_bag(other, remaps=parse_remaps(['joint_states:=/arm/joint_states'])).series
    np.testing.assert_array_equal(s.joints.position, run.joints.position)


def test_topic_of_the_wrong_type_is_named(run_and_bag: tuple[Any, Path], tmp_path: Path) -> None:
    _, bag = run_and_bag
    # The tip (PointStamped) recorded under the wrench topic's name.
    other = rewrite_bag(
        bag,
        tmp_path / 'wrongtype',
        lambda topic, msg: (
            None
            if topic == '/flexbeam/truth/root_wrench'
            else ('/flexbeam/truth/root_wrench' if topic == '/flexbeam/truth/tip' else topic, msg)
        ),
    )
    with pytest.raises(
        BagError,
        match='/flexbeam/truth/root_wrench has type geometry_msgs/msg/'
        'PointStamped, expected geometry_msgs/msg/WrenchStamped',
    ):
        read_bag(other)


def test_bad_remap_is_rejected() -> None:
    with pytest.raises(BagError, match='expected FROM:=TO'):
        parse_remaps(['joint_states=/x'])
    with pytest.raises(BagError, match='not a topic flexbeam eval reads'):
        parse_remaps(['/foo:=/bar'])


def test_a_message_breaking_the_contract_is_counted_not_fatal(
    run_and_bag: tuple[Any, Path], tmp_path: Path
) -> None:
    run, bag = run_and_bag
    seen = []

    def break_one_beam(topic: str, msg: Any) -> tuple[str, Any]:
        if topic == '/flexbeam/truth/beam' and not seen:
            seen.append(msg)
            return topic, dataclasses.replace(msg, fields=[])  # no r, u, u_dot fields
        return topic, msg

    contents = read_bag(rewrite_bag(bag, tmp_path / 'onebad', break_one_beam))
    assert contents.bad_messages == {'/flexbeam/truth/beam': 1}
    assert contents.series.truth_beam is not None
    assert contents.series.truth_beam.t.size == run.truth_beam.t.size - 1

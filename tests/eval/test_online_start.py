"""eval on a bag whose recording started late: the offline observer starts from the online
estimate (/flexbeam/estimate/control) at the first sample, or eval says why the two differ."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexbeam_bringup.eval_cli import eval_parameters, stored_parameters
from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.bag.writer import BagWriter
from flexbeam_msgs_py.control_message import control_msg
from flexbeam_observer.bag_series import ESTIMATE_CONTROL, read_bag
from flexbeam_observer.evaluation import Evaluation, evaluate, format_table
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

from .bags import rewrite_bag

JOINTS = ('joint1', 'joint2', 'joint3')
LATE_S = 0.05
"""The recorder joins the run this long after its first sample."""
CONTROL_LAG = 2
"""The control topic's first recorded message comes this many samples after /joint_states'."""


def _late_bag(source: Path, target: Path, with_control: bool) -> Path:
    # The bag `ros2 bag record` gives when started LATE_S into the run of `source`: every
    # message before is lost; with the observer node's control messages (its whole state per
    # sample), which the first CONTROL_LAG samples miss too (topics are subscribed one by one).
    params = eval_parameters(stored_parameters(source), None, ())
    joints = read_bag(source).series.joints
    assert joints.effort is not None
    assert joints.velocity is not None
    observer = Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')),
                        params)
    start_ns = None
    control = []
    for k, t in enumerate(joints.t):
        e = observer.update(t, joints.position[k], joints.velocity[k], joints.effort[k])
        control.append((round(t * 1e9), control_msg(t, JOINTS, e.theta, e.dtheta, e.joint_load,
                                                    e.q, e.dq)))
    with BagReader(source) as reader:
        start_ns = reader.start_ns + round(LATE_S * 1e9)
        kept = [m for m in reader.messages(list(reader.topics)) if m[1] >= start_ns]
        types, custom = reader.topics, reader.custom_data
    first_sample = min(t_ns for topic, t_ns, _ in kept if topic == '/joint_states')
    control = [c for c in control if c[0] >= first_sample][CONTROL_LAG:]
    with BagWriter(target) as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        for topic, type_name in types.items():
            writer.add_topic(topic, type_name)
        if with_control:
            writer.add_topic(ESTIMATE_CONTROL, topics.ESTIMATE_CONTROL.type)
            kept += [(ESTIMATE_CONTROL, t_ns, msg) for t_ns, msg in control]
        for topic, t_ns, msg in sorted(kept, key=lambda m: m[1]):
            writer.write(topic, t_ns, msg)
    return target


def _evaluate(bag: Path) -> Evaluation:
    contents = read_bag(bag)
    params = eval_parameters(stored_parameters(bag), None, ())
    return evaluate(contents.series, params, restarts=contents.restarts,
                    online_start=contents.online_start)


@pytest.fixture(scope='module')
def late(short_bag: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp('late')
    return (_late_bag(short_bag, folder / 'with_control', True),
            _late_bag(short_bag, folder / 'without_control', False))


def test_late_bag_with_the_control_topic_starts_from_the_online_estimate(
        late: tuple[Path, Path]) -> None:
    contents = read_bag(late[0])
    assert contents.online_start is not None
    assert contents.online_start.index == CONTROL_LAG
    evaluation = _evaluate(late[0])
    assert evaluation.started_online
    # Like with like: the same observer from the same state on the same samples.
    assert set(evaluation.online_difference) >= {'θ̂ [rad]', 'û(t,l) [m]', "EI û'''(t,0) [N]"}
    assert max(evaluation.online_difference.values()) <= 1e-9
    # The samples before the first online estimate are left out, and the table says so.
    assert evaluation.series.joints.t[0] == contents.series.joints.t[CONTROL_LAG]
    text = format_table(evaluation)
    assert 'started from the online estimate at t = ' in text
    assert f'the {CONTROL_LAG} joint samples before it' in text


def test_late_bag_without_it_says_why_offline_and_online_differ(
        late: tuple[Path, Path]) -> None:
    evaluation = _evaluate(late[1])
    assert not evaluation.started_online
    # A fresh start LATE_S into the run is not the online observer there.
    assert max(evaluation.online_difference.values()) > 1e-3
    line = [ln for ln in format_table(evaluation).splitlines() if ln.startswith('offline vs')]
    assert len(line) == 2
    assert 'starts afresh' in line[1]
    assert f'no {ESTIMATE_CONTROL}' in line[1]


def test_a_bag_from_the_first_sample_needs_no_explanation(short_bag: Path) -> None:
    evaluation = _evaluate(short_bag)
    assert not evaluation.started_online
    assert evaluation.start == ''


def test_online_estimate_of_other_modes_is_not_used(late: tuple[Path, Path]) -> None:
    contents = read_bag(late[0])
    params = eval_parameters(stored_parameters(late[0]), None, ('beam.modes:=4',))
    evaluation = evaluate(contents.series, params, online_start=contents.online_start)
    assert not evaluation.started_online
    assert 'has 8 beam modes, the offline observer beam.modes = 4' in evaluation.start
    assert evaluation.series.estimate_joints is not None
    assert np.isfinite(evaluation.series.estimate_joints.position).all()


def _without(topic: str, stamps_ns: set[int]) -> Callable[[str, Any], tuple[str, Any] | None]:
    def transform(name: str, msg: Any) -> tuple[str, Any] | None:
        if name == topic and conversions.stamp_to_ns(msg.header.stamp) in stamps_ns:
            return None
        return name, msg
    return transform


@pytest.mark.parametrize(('topic', 'says'), [
    ('/joint_states', 'the bag lacks 2 joint samples the online observer answered'),
    ('/flexbeam/estimate/joint_states', "2 of the bag's 99 joint samples have no online"),
], ids=['recorder-lost-samples', 'observer-lost-samples'])
def test_eval_says_where_the_inputs_of_offline_and_online_differ(
        late: tuple[Path, Path], tmp_path: Path, topic: str, says: str) -> None:
    t = read_bag(late[0]).series.joints.t
    lost = {conversions.seconds_to_ns(s) for s in t[40:42]}
    bag = rewrite_bag(late[0], tmp_path / 'lossy', _without(topic, lost))
    evaluation = _evaluate(bag)
    assert evaluation.started_online
    assert says in evaluation.start
    assert says in format_table(evaluation)


def test_an_estimate_topic_with_repeated_stamps_is_compared(short_bag: Path,
                                                            tmp_path: Path) -> None:
    # Two observer nodes on one graph publish every estimate twice (seen on a shared ROS
    # domain: a stray observer): eval compared them with np.intersect1d(assume_unique=True)
    # and stopped with an IndexError.
    with BagReader(short_bag) as reader:
        messages = list(reader.messages(list(reader.topics)))
        types, custom = reader.topics, reader.custom_data
    estimates = [m for m in messages if m[0] == '/flexbeam/estimate/joint_states']
    with BagWriter(tmp_path / 'twice') as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        for topic, type_name in types.items():
            writer.add_topic(topic, type_name)
        for topic, t_ns, msg in sorted(messages + estimates, key=lambda m: m[1]):
            writer.write(topic, t_ns, msg)
    evaluation = _evaluate(tmp_path / 'twice')
    assert evaluation.online_difference['θ̂ [rad]'] <= 1e-9

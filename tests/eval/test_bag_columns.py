"""read_bag (runs through admit_many, series built from arrays) = the message-by-message rules.

The reference below is the contract written out one message at a time: rosbags' reader,
the generic deserialiser, the conversions' per-message readers and `InputGuard.admit` per
joint sample. A bag with damaged and reordered messages must give the same `BagContents`.
"""

import collections
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexbeam_msgs_py import conversions
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.node.input_guard import InputGuard, Verdict
from flexbeam_observer.bag_series import read_bag
from flexbeam_observer.series import BeamSeries, JointSeries, TimeSeries, WrenchSeries

from .bags import rewrite_bag, write_series_bag
from .synthetic import synthetic_run

JOINTS = ('joint1', 'joint2', 'joint3')


def _optional(rows: list) -> np.ndarray | None:
    return None if any(row is None for row in rows) else np.array(rows, dtype=np.float64)


def reference(path: Path) -> dict[str, Any]:
    """Every contract topic of the bag, message by message."""
    guard = InputGuard('eval /joint_states', {'position': 3, 'velocity': 3, 'effort': 3}, 1e-3,
                       optional=frozenset({'velocity', 'effort'}))
    bad: collections.Counter[str] = collections.Counter()
    by_topic: dict[str, list] = collections.defaultdict(list)
    with BagReader(path) as reader:
        for topic, t_ns, msg in reader.messages(list(reader.topics)):
            by_topic[topic].append((t_ns, msg))
    samples, restarts = [], []
    decoded = [guard.convert(lambda m=msg: conversions.joint_state_arrays(m, JOINTS))
               for _, msg in by_topic['/joint_states']]
    # A velocity or effort at least half the decodable samples carry is required.
    usable = [sample for sample in decoded if sample is not None]
    carried = [name for name in ('velocity', 'effort')
               if 2 * sum(getattr(s, name) is not None for s in usable) >= len(usable)
               and any(getattr(s, name) is not None for s in usable)]
    for sample in decoded:
        if sample is None:
            continue
        if any(getattr(sample, name) is None for name in carried):
            guard.reject('malformed', 'a field most samples carry is missing')
            continue
        empty = np.empty(0)
        admission = guard.admit(sample.t, position=sample.position,
                                velocity=empty if sample.velocity is None else sample.velocity,
                                effort=empty if sample.effort is None else sample.effort)
        if admission.verdict is Verdict.DROP:
            continue
        if admission.verdict is Verdict.RESTART:
            restarts.append(len(samples))
        samples.append(sample)

    def good(topic: str, read: Any) -> list:
        out = []
        for t_ns, msg in by_topic[topic]:
            try:
                out.append((t_ns, read(msg)))
            except MessageError:
                bad[topic] += 1
        return out

    def joint_series(rows: list) -> JointSeries | None:
        if not rows:
            return None
        return JointSeries(np.array([s.t for s in rows]), np.array([s.position for s in rows]),
                           _optional([s.velocity for s in rows]),
                           _optional([s.effort for s in rows]))

    commands = [(t_ns / 1e9, tau) for t_ns, tau in good(
        '/effort_controller/commands', lambda m: conversions.effort_command_array(m, 3))
        if tau is not None]
    tips = [s for _, s in good('/flexbeam/truth/tip', conversions.tip_values)]
    wrenches = [s for _, s in good('/flexbeam/truth/root_wrench',
                                   conversions.root_wrench_values)]
    beams = [f for _, f in good('/flexbeam/truth/beam', conversions.beam_cloud_arrays)]
    estimate = [s for _, s in good('/flexbeam/estimate/joint_states',
                                   lambda m: conversions.joint_state_arrays(m, JOINTS))]
    return {
        'joints': joint_series(samples),
        'restarts': tuple(restarts),
        'dropped': guard.counts,
        'command': TimeSeries(np.array([t for t, _ in commands]),
                              np.array([v for _, v in commands])),
        'tip': TimeSeries(np.array([s.t for s in tips]), np.array([s.deflection for s in tips])),
        'wrench': WrenchSeries(np.array([s.t for s in wrenches]),
                               np.array([s.moment for s in wrenches]),
                               np.array([s.shear for s in wrenches])),
        'beam': BeamSeries(np.array([f.t for f in beams]), beams[0].r,
                           np.array([f.u for f in beams]), np.array([f.u_dot for f in beams])),
        'estimate': joint_series(estimate),
        'bad': dict(bad),
    }


def _stamp(msg: Any, t_ns: int) -> Any:
    header = dataclasses.replace(msg.header, stamp=conversions.stamp_from_ns(t_ns))
    return dataclasses.replace(msg, header=header)


class Damage:
    """Breaks chosen messages of each topic (by their index in the topic)."""

    def __init__(self, velocity_all_nan: bool) -> None:
        self.seen: collections.Counter[str] = collections.Counter()
        self.velocity_all_nan = velocity_all_nan

    def __call__(self, topic: str, msg: Any) -> tuple[str, Any]:
        k = self.seen[topic]
        self.seen[topic] += 1
        if topic == '/joint_states':
            msg = dataclasses.replace(msg, position=np.array(msg.position),
                                      velocity=np.array(msg.velocity))
            if k == 5:
                msg.position[1] = math.nan  # partial NaN: dropped
            elif k == 9:
                msg = _stamp(msg, 8_000_000)  # the stamp of sample 8: repeated
            elif k == 12:
                msg = _stamp(msg, 3_000_000)  # back in time: dropped
            elif k == 20:
                msg.velocity[0] = 5e3  # beyond the physical bound
            elif k == 30 and self.velocity_all_nan:
                msg.velocity[:] = math.nan  # read as no velocity: this sample is dropped
            elif k >= 100:
                msg = _stamp(msg, 150_000_000 + k * 1_000_000)  # a gap: restart
        elif topic == '/effort_controller/commands':
            data = np.array(msg.data)
            if k == 3:
                data[:] = math.nan  # no command
            elif k == 4:
                data[2] = math.nan  # broken
            msg = dataclasses.replace(msg, data=data)
        elif topic == '/flexbeam/truth/tip' and k == 2:
            msg = dataclasses.replace(msg, point=dataclasses.replace(msg.point, y=math.nan))
        elif topic == '/flexbeam/truth/root_wrench' and k == 1:
            wrench = dataclasses.replace(msg.wrench, force=dataclasses.replace(
                msg.wrench.force, y=math.inf))
            msg = dataclasses.replace(msg, wrench=wrench)
        elif topic == '/flexbeam/truth/beam' and k == 3:
            # One deflection u(t, r_3) NaN in the point data: the message breaks the rules.
            data = np.array(msg.data, dtype=np.uint8)
            at = data.tobytes().index(conversions.beam_cloud_arrays(msg).u[3].tobytes())
            data[at:at + 8] = np.frombuffer(np.float64(math.nan).tobytes(), dtype=np.uint8)
            msg = dataclasses.replace(msg, data=data)
        elif topic == '/flexbeam/estimate/joint_states' and k == 6:
            msg = dataclasses.replace(msg, position=np.array(msg.position) * math.nan)
        return topic, msg


@pytest.fixture(scope='module')
def clean_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_series_bag(synthetic_run(duration=0.3), tmp_path_factory.mktemp('c') / 'run')


def assert_equal(a: Any, b: Any) -> None:
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_equal(getattr(a, f.name), getattr(b, f.name))
    elif a is None or b is None:
        assert a is None
        assert b is None
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('velocity_all_nan', [False, True])
def test_damaged_bag_reads_as_message_by_message(clean_bag: Path, tmp_path: Path,
                                                   velocity_all_nan: bool) -> None:
    bag = rewrite_bag(clean_bag, tmp_path / 'damaged', Damage(velocity_all_nan))
    expected = reference(bag)
    contents = read_bag(bag)
    s = contents.series
    assert_equal(s.joints, expected['joints'])
    assert s.joints.velocity is not None  # one sample without velocity costs only itself
    assert contents.restarts == expected['restarts'] == (s.joints.t.size - 201,)
    assert contents.dropped == expected['dropped']
    assert contents.dropped['malformed'] == int(velocity_all_nan)
    assert {reason for reason, n in contents.dropped.items() if n} == {
        'non_finite', 'time_repeated', 'time_backwards', 'out_of_range', 'gap',
        *(['malformed'] if velocity_all_nan else [])}
    assert contents.bad_messages == expected['bad']
    assert contents.bad_messages['/effort_controller/commands'] == 1
    assert contents.bad_messages['/flexbeam/truth/beam'] == 1
    for got, want in ((s.command, 'command'), (s.truth_tip, 'tip'),
                      (s.truth_wrench, 'wrench'), (s.truth_beam, 'beam'),
                      (s.estimate_joints, 'estimate')):
        assert_equal(got, expected[want])

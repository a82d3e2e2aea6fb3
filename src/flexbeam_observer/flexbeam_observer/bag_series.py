"""Read a rosbag2 bag of the message contract into a `RunSeries`; write a copy with estimates.

`read_bag` is one `flexbeam_msgs_py.bag.reader.read_topics` call (each message through its
topic's reader in `flexbeam_msgs_py.conversions`), then the series from those arrays. The
/joint_states samples pass the observer node's `InputGuard` (dropped and counted as the node
would; a sample after a gap restarts the observer); bad messages of other topics are left out
and counted. Stamped messages sit at their header stamp, the torque command (no header) at its
log time. The online estimate (``/flexbeam/estimate/control``) at the first joint sample that
has one is kept (`OnlineStart`) so ``flexbeam eval`` can start its offline observer there.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import copy
from dataclasses import dataclass, field
import functools
import itertools
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.reader import BagReader, TopicValues, read_topics
from flexbeam_msgs_py.bag.writer import PARAMETERS_KEY, BagWriter
from flexbeam_msgs_py.control_message import ControlEstimate, control_arrays
from flexbeam_msgs_py.errors import BagError, MessageError, ParameterError
from flexbeam_msgs_py.node.input_guard import InputGuard
from flexbeam_msgs_py.params.schema import parse_params_text
from flexbeam_msgs_py.qos import DEFAULT
from flexbeam_observer.series import BeamSeries, JointSeries, RunSeries, TimeSeries, WrenchSeries

NS_PER_S = 1e9
_S = TypeVar('_S', TimeSeries, WrenchSeries)

STORED_PARAMETERS_KEY = PARAMETERS_KEY

# Contract topics (absolute default names) this module reads. TRUTH_JOINTS is recorded by
# flexbeam sil with measurement faults on; ESTIMATE_CONTROL is the observer node's state.
MEASUREMENT, COMMAND, ESTIMATE_JOINTS, ESTIMATE_CONTROL = (topics.absolute(t.name) for t in (
    topics.JOINT_STATES, topics.EFFORT_COMMAND, topics.ESTIMATE_JOINT_STATES,
    topics.ESTIMATE_CONTROL))
TRUTH_BEAM, ESTIMATE_BEAM, TRUTH_TIP, ESTIMATE_TIP, TRUTH_WRENCH, ESTIMATE_WRENCH = (
    topics.absolute(t.name) for t in (topics.TRUTH_BEAM, topics.ESTIMATE_BEAM, topics.TRUTH_TIP,
                                      topics.ESTIMATE_TIP, topics.TRUTH_ROOT_WRENCH,
                                      topics.ESTIMATE_ROOT_WRENCH))
TRUTH_JOINTS = '/flexbeam/truth/joint_states'
# Topic → its contract (type), and the series field each fills in `read_bag`.
_CONTRACT = {**{topics.absolute(t.name): t for t in topics.TOPICS},
             TRUTH_JOINTS: topics.JOINT_STATES, ESTIMATE_CONTROL: topics.ESTIMATE_CONTROL}
READ_TOPICS = (MEASUREMENT, COMMAND, ESTIMATE_JOINTS, TRUTH_BEAM, ESTIMATE_BEAM, TRUTH_TIP,
               ESTIMATE_TIP, TRUTH_WRENCH, ESTIMATE_WRENCH, TRUTH_JOINTS, ESTIMATE_CONTROL)


@dataclass(frozen=True)
class OnlineStart:
    """The online observer's estimate (θ̂, dθ̂/dt, q̂, q̂̇, F̂ as published) at a joint sample.

    ``index`` into ``RunSeries.joints``: the first usable sample with a valid control message.
    """

    index: int
    estimate: ControlEstimate

    @property
    def state(self) -> NDArray[np.float64]:
        """The observer state x̂ = [θ̂, q̂, dθ̂/dt, q̂̇] (`Observer.state`'s order)."""
        e = self.estimate
        return np.concatenate((e.theta, e.q, e.dtheta, e.dq))


@dataclass(frozen=True)
class BagContents:
    """A bag read into arrays, with what was dropped on the way."""

    series: RunSeries
    # Joint samples after a gap or clock reset (the observer restarts there).
    restarts: tuple[int, ...] = ()
    # Joint samples the input guard dropped, per reason.
    dropped: dict[str, int] = field(default_factory=dict)
    # Messages of the other topics that break the contract, per topic (left out: a long
    # recording with a few damaged messages still evaluates).
    bad_messages: dict[str, int] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)  # flexbeam sil's parameters
    online_start: OnlineStart | None = None


def parse_remaps(remaps: list[str] | tuple[str, ...]) -> dict[str, str]:
    """Parse ``FROM:=TO`` topic remappings (as ``--ros-args -r``) into contract → bag names.

    Names are made absolute, so ``joint_states:=/arm/joint_states`` works. BagError: a
    remapping without ``:=`` or naming no topic eval reads.
    """
    out: dict[str, str] = {}
    for text in remaps:
        source, sep, target = text.partition(':=')
        if not sep or not source or not target:
            msg = f'remapping {text!r}: expected FROM:=TO, e.g. joint_states:=/arm/joint_states'
            raise BagError(msg)
        name = topics.absolute(source)
        if name not in READ_TOPICS:
            raise BagError(f'remapping {text!r}: {name} is not a topic flexbeam eval reads')
        out[name] = topics.absolute(target)
    return out


def read_series(
    path: str | Path,
    joints: tuple[str, ...] = topics.JOINT_NAMES,
    remaps: Mapping[str, str] | None = None,
    period: float = 1e-3,
) -> RunSeries:
    """Read a bag into a `RunSeries` (see :func:`read_bag` for the details)."""
    return read_bag(path, joints, remaps, period).series


def read_bag(
    path: str | Path,
    joints: tuple[str, ...] = topics.JOINT_NAMES,
    remaps: Mapping[str, str] | None = None,
    period: float = 1e-3,
) -> BagContents:
    """Read every contract topic of a bag (directory or bare ``.mcap``) into arrays.

    ``joints`` in model order (the JointStates may list them in any order, with extra joints);
    ``remaps``: contract topic (absolute default name) → name in the bag; ``period``
    1/sim.rate_hz [s], the input guard's unit of gaps. BagError: missing, truncated or corrupt
    bag; no /joint_states topic or no usable sample in it; a topic of the wrong type.
    """
    names = {topic: (remaps or {}).get(topic, topic) for topic in READ_TOPICS}
    guard = InputGuard(f'eval {names[MEASUREMENT]}', {'position': 3, 'velocity': 3, 'effort': 3},
                       period, optional=frozenset({'velocity', 'effort'}))

    def joint_sample(msg: Any) -> conversions.JointSample:
        return conversions.joint_state_arrays(msg, joints)

    readers: dict[str, Callable[[Any], Any]] = {
        MEASUREMENT: lambda msg: guard.convert(lambda: joint_sample(msg)),
        COMMAND: lambda msg: conversions.effort_command_array(msg, len(joints)),
        ESTIMATE_JOINTS: joint_sample, TRUTH_JOINTS: joint_sample,
        TRUTH_BEAM: conversions.beam_cloud_arrays, ESTIMATE_BEAM: conversions.beam_cloud_arrays,
        TRUTH_TIP: conversions.tip_values, ESTIMATE_TIP: conversions.tip_values,
        TRUTH_WRENCH: conversions.root_wrench_values,
        ESTIMATE_WRENCH: conversions.root_wrench_values,
        ESTIMATE_CONTROL: lambda msg: msg,  # read in `_online_start`
    }
    bag = read_topics(path, {names[topic]: (_CONTRACT[topic].type, readers[topic])
                             for topic in READ_TOPICS})
    if names[MEASUREMENT] not in bag.topics:
        raise BagError(f'{path}: no {names[MEASUREMENT]} topic (has: '
                       f'{", ".join(sorted(bag.types)) or "none"}); remap with --remap '
                       f'joint_states:=NAME')
    read = {topic: bag.topics.get(names[topic], TopicValues[Any]()) for topic in READ_TOPICS}
    measurement, restarts = _measurement(read[MEASUREMENT].values, guard)
    if measurement is None:
        raise BagError(f'{path}: no usable {MEASUREMENT} sample')
    command = [(t_ns, tau) for t_ns, tau in zip(read[COMMAND].log_ns, read[COMMAND].values,
                                                 strict=True) if tau is not None]
    series = RunSeries(
        joint_names=joints, joints=measurement,
        command=TimeSeries(np.array([t for t, _ in command], dtype=np.int64) / NS_PER_S,
                           np.array([tau for _, tau in command])) if command else None,
        estimate_joints=_joint_series(read[ESTIMATE_JOINTS].values),
        truth_beam=_beam_series(read[TRUTH_BEAM].values),
        estimate_beam=_beam_series(read[ESTIMATE_BEAM].values),
        truth_tip=_columns(TimeSeries, read[TRUTH_TIP].values, 't', 'deflection'),
        estimate_tip=_columns(TimeSeries, read[ESTIMATE_TIP].values, 't', 'deflection'),
        truth_wrench=_columns(WrenchSeries, read[TRUTH_WRENCH].values, 't', 'moment', 'shear'),
        estimate_wrench=_columns(WrenchSeries, read[ESTIMATE_WRENCH].values, 't', 'moment',
                                 'shear'),
        truth_joints=_joint_series(read[TRUTH_JOINTS].values),
        target=stored_target(bag.custom_data),
    )
    bad = {topic: read[topic].bad for topic in READ_TOPICS if read[topic].bad}
    return BagContents(series, restarts, guard.counts, bad, bag.custom_data,
                       _online_start(read[ESTIMATE_CONTROL].values, joints, measurement.t))


def _measurement(samples: list[conversions.JointSample | None], guard: InputGuard
                 ) -> tuple[JointSeries | None, tuple[int, ...]]:
    # The samples the guard converted (None: it dropped the message), in bag order through
    # the guard as in the observer node. A velocity or effort that at least half of them
    # carry is a field of the topic: a sample without it is dropped as malformed (as the node
    # drops a JointState without effort), so one such sample does not cost the topic that
    # field; a field most samples lack (a driver without velocities) is none of the topic's.
    decoded = [sample for sample in samples if sample is not None]
    carried = [name for name in ('velocity', 'effort')
               if (present := sum(getattr(s, name) is not None for s in decoded)) > 0
               and 2 * present >= len(decoded)]
    kept = []
    for sample in decoded:
        absent = [name for name in carried if getattr(sample, name) is None]
        if absent:
            guard.reject('malformed', f'no {absent[0]} (empty or all NaN) where most samples '
                                      'have one')
        else:
            kept.append(sample)
    usable: list[conversions.JointSample] = []
    restart: list[bool] = []
    # Runs of one layout (which optional fields are present) through `admit_many`, in order:
    # the guard's state carries over from run to run.
    for _, run in itertools.groupby(kept, key=lambda s: (s.velocity is None, s.effort is None)):
        group = list(run)
        velocity, effort = (np.array([getattr(s, name) for s in group]).reshape(len(group), -1)
                            if getattr(group[0], name) is not None
                            else np.zeros((len(group), 0)) for name in ('velocity', 'effort'))
        admissions = guard.admit_many([s.t for s in group],
                                      position=np.array([s.position for s in group]),
                                      velocity=velocity, effort=effort)
        usable += [s for s, use in zip(group, admissions.usable.tolist(), strict=True) if use]
        restart += admissions.restarts[admissions.usable].tolist()
    return _joint_series(usable), tuple(np.flatnonzero(restart).tolist())


def _joint_series(samples: list[conversions.JointSample]) -> JointSeries | None:
    # A velocity or effort missing in any sample is None for the whole series (it cannot be
    # filled in honestly; the observer then estimates θ̇ throughout).
    if not samples:
        return None

    def column(name: str) -> NDArray[np.float64] | None:
        values = [getattr(s, name) for s in samples]
        return None if any(v is None for v in values) else np.array(values, dtype=np.float64)

    return JointSeries(np.array([s.t for s in samples]),
                       np.array([s.position for s in samples], dtype=np.float64),
                       column('velocity'), column('effort'))


def _columns(cls: type[_S], samples: list[Any], *names: str) -> _S | None:
    # The series `cls` of one array per reader field (tip: t, u(t,l); wrench: t, EI u''(t,0),
    # EI u'''(t,0)), None for a topic without messages.
    return cls(*(np.array([getattr(s, name) for s in samples]) for name in names)
               ) if samples else None


def _online_start(messages: list[Any], joints: tuple[str, ...],
                  joint_t: NDArray[np.float64]) -> OnlineStart | None:
    # The first control message at a usable joint sample's stamp whose entries are the
    # joints and then beam_mode_1..N (N ≥ 1) with finite values; others are passed over.
    for msg in messages:
        t = conversions.stamp_to_seconds(msg.header.stamp)
        index = int(np.searchsorted(joint_t, t))
        n_modes = len(msg.name) - len(joints)
        if index == joint_t.size or joint_t[index] != t or n_modes < 1:
            continue
        try:
            return OnlineStart(index, control_arrays(msg, joints, n_modes))
        except MessageError:
            continue
    return None


def parse_stored_parameters(text: str) -> dict[str, Any]:
    """Dotted names → values of the params YAML stored in a bag (`parse_params_text`).

    ``flexbeam eval`` needs them twice (its parameters and θd for Fig. 2), and the YAML parse
    costs ≈ 9 ms (pure-Python loader): the text is parsed once per process, each caller gets
    its own copy. ParameterError: not a valid params file.
    """
    return copy.deepcopy(_parsed_parameters(text))


@functools.lru_cache(maxsize=4)
def _parsed_parameters(text: str) -> dict[str, Any]:
    return parse_params_text(text, source='parameters stored in the bag')


def stored_target(custom_data: Mapping[str, str]) -> NDArray[np.float64] | None:
    """θd (``controller.target_positions``) from the parameters stored in a bag, if any.

    Only for drawing the target in Fig. 2: a value that is not three finite numbers is ignored
    rather than failing the read.
    """
    text = custom_data.get(STORED_PARAMETERS_KEY)
    if not text:
        return None
    try:
        # The cached parse itself (no deep copy): one value is read and copied into an array.
        value = _parsed_parameters(text).get('controller.target_positions')
        target = np.array(value, dtype=np.float64)
    except (ParameterError, TypeError, ValueError):
        return None
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        return None
    return target


def _beam_series(fields: list[conversions.BeamField]) -> BeamSeries | None:
    # Every message must sample the beam at the same points r_k.
    if not fields:
        return None
    r = fields[0].r
    same = [f.r.shape == r.shape for f in fields]
    if all(same):
        same = (np.array([f.r for f in fields]) == r).all(axis=1).tolist()
    if not all(same):
        f = fields[same.index(False)]
        raise BagError(f'beam sample points change within the bag (at t = {f.t:.6f} s)')
    return BeamSeries(
        t=np.array([f.t for f in fields]),
        r=np.asarray(r, dtype=np.float64),
        u=np.array([f.u for f in fields], dtype=np.float64),
        u_dot=np.array([f.u_dot for f in fields], dtype=np.float64),
    )


OFFLINE_PREFIX = '/flexbeam/offline/estimate/'
"""Namespace of the offline estimates in an ``--output-bag`` copy (docs/evaluation.md)."""

OFFLINE_TOPICS = {
    'joint_states': topics.ESTIMATE_JOINT_STATES,
    'beam': topics.ESTIMATE_BEAM,
    'tip': topics.ESTIMATE_TIP,
    'root_wrench': topics.ESTIMATE_ROOT_WRENCH,
}


def _offline_messages(offline: RunSeries) -> list[tuple[int, str, Any]]:
    # The offline estimates as (t_ns, topic, msg) by time, built by the contract's builders.
    joints, beam = offline.estimate_joints, offline.estimate_beam
    tip, wrench = offline.estimate_tip, offline.estimate_wrench
    out: list[tuple[float, str, Any]] = []
    if joints is not None:
        out += [(t, 'joint_states', conversions.joint_state_msg(
            t, offline.joint_names, joints.position[k],
            None if joints.velocity is None else joints.velocity[k]))
            for k, t in enumerate(joints.t)]
    if beam is not None:
        out += [(t, 'beam', conversions.beam_cloud_msg(t, beam.r, beam.u[k], beam.u_dot[k]))
                for k, t in enumerate(beam.t)]
    if tip is not None:
        length = float(beam.r[-1]) if beam is not None else float('nan')
        out += [(t, 'tip', conversions.tip_msg(t, length, float(value)))
                for t, value in zip(tip.t, tip.values, strict=True)]
    if wrench is not None:
        out += [(t, 'root_wrench', conversions.root_wrench_msg(t, float(moment), float(shear)))
                for t, moment, shear in zip(wrench.t, wrench.moment, wrench.shear, strict=True)]
    return sorted(((conversions.seconds_to_ns(t), OFFLINE_PREFIX + name, msg)
                   for t, name, msg in out), key=lambda item: item[0])


def write_with_estimates(
    source: str | Path, target: str | Path, offline: RunSeries, overwrite: bool = False
) -> dict[str, int]:
    """Copy a bag and add the offline estimates of ``offline`` under ``OFFLINE_PREFIX``.

    ``offline`` comes from `flexbeam_observer.evaluation.run_observer`; ``target`` is a new
    bag directory (MCAP, zstd, version 9). Every source message is copied byte for byte at its
    log time, with the ``custom_data``; contract topics keep their QoS, others get the ROS
    default. Returns the messages written per topic.
    """
    added = _offline_messages(offline)
    with BagReader(source) as reader, BagWriter(target, overwrite=overwrite) as writer:
        for key, value in reader.custom_data.items():
            writer.set_custom_data(key, value)
        present = reader.topics
        for topic, type_name in present.items():
            # Other topics (/rosout, ...) get the ROS default profile.
            writer.add_topic(topic, type_name, _CONTRACT[topic].qos if topic in _CONTRACT
                             else DEFAULT)
        for name, contract in OFFLINE_TOPICS.items():
            writer.add_topic(OFFLINE_PREFIX + name, contract.type, contract.qos)
        index = 0
        for topic, t_ns, data in reader.raw_messages(list(present)):
            while index < len(added) and added[index][0] <= t_ns:
                writer.write(added[index][1], added[index][0], added[index][2])
                index += 1
            writer.write_raw(topic, t_ns, data)
        for t_ns, topic, msg in added[index:]:
            writer.write(topic, t_ns, msg)
        return dict(writer.counts)


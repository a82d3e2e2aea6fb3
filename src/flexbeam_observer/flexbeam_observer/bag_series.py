"""Read a rosbag2 bag of the message contract into a `RunSeries`; write a copy with estimates.

Messages come through `flexbeam_msgs_py.mcap_read` (an MCAP bag's messages per topic from its
indexes, with numpy) or, for anything it does not handle (sqlite3, a damaged file, ...),
flexbeam_msgs_py's `BagReader`, and are decoded by flexbeam_msgs_py's CDR column readers and
conversions, the same rules the nodes use, so nothing here knows a message layout: whole
topics at once, and only the messages a column reader cannot take (another layout, a
non-finite value) one by one. The /joint_states samples pass the same `InputGuard` as in the
observer node (`admit_many` over the clean rows, in order with the others): a sample the node
would drop (NaN, missing joint, repeated stamp, ...) is dropped and counted here too, and a
sample after a gap is marked as a restart of the observer.

Stamped messages are placed at their header stamp; the torque command (Float64MultiArray, no
header) at its log time, which ``flexbeam sil`` writes as the simulation time of the step.

A bag of the nodes may hold ``/flexbeam/estimate/control`` (the observer's whole state per
sample, `flexbeam_msgs_py.control_message`): the online estimate at the first joint sample
that has one is kept (`OnlineStart`), so that ``flexbeam eval`` can start its offline observer
there, from the same state, when ``ros2 bag record`` started after the observer.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Iterator, Mapping
import contextlib
import copy
from dataclasses import dataclass, field, replace
import functools
import gc
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py import cdr, conversions, topics
from flexbeam_msgs_py.bag import BagReader, BagWriter
from flexbeam_msgs_py.control_message import ControlEstimate, entry_names
from flexbeam_msgs_py.errors import BagError, MessageError, ParameterError
from flexbeam_msgs_py.mcap_read import open_mcap_bag
from flexbeam_msgs_py.node.input_guard import InputGuard, Verdict
from flexbeam_msgs_py.params.schema import parse_params_text
from flexbeam_msgs_py.qos import DEFAULT, QosProfile
from flexbeam_observer.series import BeamSeries, JointSeries, RunSeries, TimeSeries, WrenchSeries

NS_PER_S = 1e9
T = TypeVar('T')
G = TypeVar('G', bound=np.generic)

STORED_PARAMETERS_KEY = 'flexbeam.parameters'
"""``custom_data`` key of the parameters ``flexbeam sil`` stores (docs/architecture.md)."""

# Contract topics (absolute default names) this module reads, with the series field they fill.
MEASUREMENT = topics.absolute(topics.JOINT_STATES.name)
COMMAND = topics.absolute(topics.EFFORT_COMMAND.name)
ESTIMATE_JOINTS = topics.absolute(topics.ESTIMATE_JOINT_STATES.name)
TRUTH_BEAM = topics.absolute(topics.TRUTH_BEAM.name)
ESTIMATE_BEAM = topics.absolute(topics.ESTIMATE_BEAM.name)
TRUTH_TIP = topics.absolute(topics.TRUTH_TIP.name)
ESTIMATE_TIP = topics.absolute(topics.ESTIMATE_TIP.name)
TRUTH_WRENCH = topics.absolute(topics.TRUTH_ROOT_WRENCH.name)
ESTIMATE_WRENCH = topics.absolute(topics.ESTIMATE_ROOT_WRENCH.name)
# Recorded by flexbeam sil with measurement faults on (docs/architecture.md §2).
TRUTH_JOINTS = '/flexbeam/truth/joint_states'
# The observer node's state per sample (not a topic of flexbeam sil's bags).
ESTIMATE_CONTROL = topics.absolute(topics.ESTIMATE_CONTROL.name)
# The topics outside `topics.TOPICS` that eval reads, with their contract.
_OTHER_TOPICS = {TRUTH_JOINTS: topics.JOINT_STATES, ESTIMATE_CONTROL: topics.ESTIMATE_CONTROL}
READ_TOPICS = (
    MEASUREMENT,
    COMMAND,
    ESTIMATE_JOINTS,
    TRUTH_BEAM,
    ESTIMATE_BEAM,
    TRUTH_TIP,
    ESTIMATE_TIP,
    TRUTH_WRENCH,
    ESTIMATE_WRENCH,
    TRUTH_JOINTS,
    ESTIMATE_CONTROL,
)


@dataclass(frozen=True)
class OnlineStart:
    """The online observer's estimate at one joint sample of the bag.

    Attributes
    ----------
    index : int
        The joint sample (index into ``RunSeries.joints``) whose stamp the estimate has: the
        first usable one with a valid ``/flexbeam/estimate/control`` message.
    estimate : ControlEstimate
        θ̂, dθ̂/dt, q̂, q̂̇ (and F̂) there, as the observer node published them (float64).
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
    """A bag read into arrays, with what was dropped on the way.

    Attributes
    ----------
    series : RunSeries
        The run.
    restarts : tuple[int, ...]
        Indices of joint samples after a gap or clock reset (the observer restarts there).
    dropped : dict[str, int]
        Joint samples dropped by the input guard, per reason.
    bad_messages : dict[str, int]
        Messages of the other topics left out because they break the contract (NaN,
        undecodable), per topic; a long recording with a few damaged messages still evaluates.
    custom_data : dict[str, str]
        The bag's ``custom_data`` metadata (``flexbeam sil`` stores its parameters there).
    online_start : OnlineStart | None
        The online estimate at the first joint sample that has one; None when the bag has no
        usable ``/flexbeam/estimate/control`` message at a joint sample's stamp.
    """

    series: RunSeries
    restarts: tuple[int, ...] = ()
    dropped: dict[str, int] = field(default_factory=dict)
    bad_messages: dict[str, int] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)
    online_start: OnlineStart | None = None


def parse_remaps(remaps: list[str] | tuple[str, ...]) -> dict[str, str]:
    """Parse ``FROM:=TO`` topic remappings (as ``--ros-args -r``) into contract → bag names.

    Names are made absolute, so ``joint_states:=/arm/joint_states`` works.

    Raises
    ------
    BagError
        A remapping without ``:=`` or naming no contract topic.
    """
    out: dict[str, str] = {}
    for text in remaps:
        source, sep, target = text.partition(':=')
        if not sep or not source or not target:
            msg = f'remapping {text!r}: expected FROM:=TO, e.g. joint_states:=/arm/joint_states'
            raise BagError(msg)
        name = topics.absolute(source)
        if name not in READ_TOPICS:
            msg = f'remapping {text!r}: {name} is not a topic flexbeam eval reads'
            raise BagError(msg)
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
    """Read every contract topic of a bag into arrays.

    Parameters
    ----------
    path : str | Path
        Bag directory or bare ``.mcap`` file (MCAP or sqlite3 storage).
    joints : tuple[str, ...]
        Joint names in model order (parameter ``joints``); the JointState messages may list
        them in any order, with extra joints.
    remaps : Mapping[str, str] | None
        Contract topic (absolute default name) → name in the bag.
    period : float
        Nominal sample period 1/sim.rate_hz [s], the input guard's unit of gaps.

    Returns
    -------
    BagContents
        The series and what was dropped.

    Raises
    ------
    BagError
        Missing, truncated or corrupt bag; no /joint_states topic or no usable sample in it; a
        contract topic of the wrong type.
    """
    names = {topic: (remaps or {}).get(topic, topic) for topic in READ_TOPICS}
    guard = InputGuard(
        f'eval {names[MEASUREMENT]}',
        {'position': 3, 'velocity': 3, 'effort': 3},
        period,
        optional=frozenset({'velocity', 'effort'}),
    )
    acc = _Accumulator(joints, guard)
    fast = open_mcap_bag(path)
    read = None
    if fast is not None:
        wanted = _wanted(path, names, fast.topics)
        read = fast.read(list(wanted))
    if fast is not None and read is not None:
        for bag_name, messages in read.items():
            # One (messages, bytes) array when the topic has one message size (a recorded
            # topic does): no bytes object per message.
            rows = messages.rows()
            acc.add_topic(wanted[bag_name], messages.log_ns,
                          messages.payloads() if rows is None else rows)
        custom = fast.custom_data
    else:
        with BagReader(path) as reader:
            present = dict(reader.topics)
            wanted = _wanted(path, names, present)
            raw: dict[str, tuple[list[int], list[bytes]]] = {name: ([], []) for name in wanted}
            with _collector_paused():
                for bag_name, t_ns, data in reader.raw_messages(list(wanted)):
                    times, payloads = raw[bag_name]
                    times.append(t_ns)
                    payloads.append(data)
            for bag_name, (times, payloads) in raw.items():
                acc.add_topic(wanted[bag_name], times, payloads)
            custom = dict(reader.custom_data)
    with _collector_paused():
        series = replace(acc.series(path), target=stored_target(custom))
    return BagContents(series, tuple(acc.restarts), guard.counts, dict(acc.bad_messages), custom,
                       acc.online_start(series.joints.t))


def _wanted(path: str | Path, names: Mapping[str, str], present: Mapping[str, str]
            ) -> dict[str, str]:
    # Bag name -> contract topic of every contract topic the bag has, types checked.
    if names[MEASUREMENT] not in present:
        msg = (
            f'{path}: no {names[MEASUREMENT]} topic (has: '
            f'{", ".join(sorted(present)) or "none"}); remap with --remap '
            f'joint_states:=NAME'
        )
        raise BagError(msg)
    wanted = {}
    for topic, bag_name in names.items():
        if bag_name not in present:
            continue
        contract = _OTHER_TOPICS.get(topic) or topics.by_name(topic)
        expected = contract.type
        if present[bag_name] != expected:
            msg = f'{path}: topic {bag_name} has type {present[bag_name]}, expected {expected}'
            raise BagError(msg)
        wanted[bag_name] = topic
    return wanted


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    # Reading a bag creates tens of thousands of small objects that all stay alive (messages,
    # samples); the cyclic garbage collector would rescan them again and again, for ≈ 15 % of
    # the read (measured on bags/paper), and find no cycle. Paused, then restored as it was.
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def parse_stored_parameters(text: str) -> dict[str, Any]:
    """Dotted names → values of the params YAML stored in a bag (`parse_params_text`).

    ``flexbeam eval`` needs them twice (its parameters and θd for Fig. 2), and the YAML parse
    costs ≈ 9 ms (pure-Python loader): the text is parsed once per process, each caller gets
    its own copy.

    Raises
    ------
    ParameterError
        The text is not a valid params file.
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


class _Accumulator:
    """Collects the raw messages per topic, then decodes each topic at once into arrays."""

    def __init__(self, joints: tuple[str, ...], guard: InputGuard) -> None:
        self.joints = joints
        self.guard = guard
        self.restarts: list[int] = []
        self.bad_messages: collections.Counter[str] = collections.Counter()
        self._raw: dict[str, cdr.Messages] = collections.defaultdict(list)
        self._command_ns: list[int] | NDArray[np.int64] = []

    def add_topic(self, topic: str, t_ns: list[int] | NDArray[np.int64],
                  payloads: cdr.Messages) -> None:
        """Keep a contract topic's messages (log times [ns], CDR; type checked by read_bag).

        ``payloads`` is one bytes object per message, or the (messages, bytes) uint8 rows.
        """
        self._raw[topic] = payloads
        if topic == COMMAND:
            # The command has no header: its log time is its time.
            self._command_ns = t_ns

    def _good(self, topic: str, decoders: list[conversions.Decode[T]]) -> list[T]:
        # The values of the messages that keep the contract; the others are counted.
        out = []
        for decode in decoders:
            try:
                out.append(decode())
            except MessageError:
                self.bad_messages[topic] += 1
        return out

    def _measurement(self) -> JointSeries | None:
        # In bag order through the same input guard as the observer node: the clean rows of
        # a one-layout topic in runs through `admit_many`, every other message by the
        # message-by-message rules and `admit`, in order (the guard's state carries over).
        # A sample without a velocity or effort that most samples carry is dropped and
        # counted (`_carried`), before the guard sees its stamp, as the observer node drops a
        # JointState without effort: one such sample does not cost the topic that field.
        raw = self._raw[MEASUREMENT]
        rows = _JointRows.read(raw, self.joints)
        special = rows.special.tolist()
        decoders = conversions.joint_state_decoders(_picked(raw, special), self.joints)
        samples = [self.guard.convert(decode) for decode in decoders]
        carried = _carried(rows, samples)
        usable = np.zeros(rows.count, dtype=bool)
        restart = np.zeros(rows.count, dtype=bool)
        start = 0
        for k, sample in [*zip(special, samples, strict=True), (rows.count, None)]:
            if k > start:
                missing = rows.missing_block(carried)
                if missing is not None:
                    for _ in range(k - start):
                        self.guard.reject('malformed', missing)
                else:
                    batch = self.guard.admit_many(
                        rows.t[start:k],
                        position=rows.position[start:k],
                        velocity=rows.velocity[start:k],
                        effort=rows.effort[start:k],
                    )
                    usable[start:k], restart[start:k] = batch.usable, batch.restarts
            start = k + 1
            if k == rows.count:
                break
            if sample is None:
                continue
            absent = [name for name in carried if getattr(sample, name) is None]
            if absent:
                self.guard.reject('malformed', _missing_text(absent[0]))
                continue
            admission = self.guard.admit(
                sample.t,
                position=sample.position,
                velocity=_EMPTY if sample.velocity is None else sample.velocity,
                effort=_EMPTY if sample.effort is None else sample.effort,
            )
            usable[k] = admission.verdict is not Verdict.DROP
            restart[k] = admission.verdict is Verdict.RESTART
            rows.take(k, sample)
        self.restarts = np.flatnonzero(restart[usable]).tolist()
        return rows.series(usable) if usable.any() else None

    def _command(self) -> TimeSeries | None:
        raw = self._raw[COMMAND]
        if not len(raw):
            return None
        n = len(self.joints)
        data = cdr.float64_multi_array_columns(raw)
        if data is None or data.shape[1] != n:
            data, special = np.zeros((len(raw), n)), np.arange(len(raw))
        else:
            special = np.flatnonzero(~cdr.finite_rows(data))
        # Finite rows are commands; the others take the rules (all NaN: no command).
        keep = np.ones(len(raw), dtype=bool)
        decoders = conversions.effort_command_decoders(_picked(raw, special), n)
        for k, decode in zip(special.tolist(), decoders, strict=True):
            try:
                tau = decode()
            except MessageError:
                self.bad_messages[COMMAND] += 1
                tau = None
            if tau is None:
                keep[k] = False
            else:
                data[k] = tau
        if not keep.any():
            return None
        t = np.array(self._command_ns, dtype=np.int64) / NS_PER_S
        kept = _all_or(keep)
        return TimeSeries(_kept(t, kept), _kept(data, kept))

    def _joints(self, topic: str) -> JointSeries | None:
        # A recorded joint-state topic without the guard: messages breaking the contract
        # are counted and left out.
        raw = self._raw[topic]
        if not len(raw):
            return None
        rows = _JointRows.read(raw, self.joints)
        keep = np.ones(rows.count, dtype=bool)
        special = rows.special.tolist()
        decoders = conversions.joint_state_decoders(_picked(raw, special), self.joints)
        for k, decode in zip(special, decoders, strict=True):
            try:
                rows.take(k, decode())
            except MessageError:
                self.bad_messages[topic] += 1
                keep[k] = False
        return rows.series(keep) if keep.any() else None

    def _by_rules(self, topic: str, special: NDArray[np.intp],
                  decoders: list[conversions.Decode[T]]) -> list[tuple[int, T]]:
        # The rows in ``special`` by the message-by-message rules: (row, value) of those that
        # keep the contract, the others counted.
        out = []
        for k, decode in zip(special.tolist(), decoders, strict=True):
            try:
                out.append((k, decode()))
            except MessageError:
                self.bad_messages[topic] += 1
        return out

    def _stamped(self, topic: str, columns: cdr.StampedColumns | None, picked: tuple[int, int]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
        # Stamps [s] and the two values the contract reads of fixed-layout stamped messages;
        # rows where either is not finite (or all, without one layout) are left to the rules.
        count = len(self._raw[topic])
        if columns is None:
            return np.zeros(count), np.zeros((count, 2)), np.arange(count)
        values = columns.values[:, list(picked)]
        return (columns.stamp_ns / NS_PER_S, values,
                np.flatnonzero(~cdr.finite_rows(values)))

    def _stamped_rows(
        self, topic: str, columns: cdr.StampedColumns | None, picked: tuple[int, int],
        decoders: Callable[[cdr.Messages], list[conversions.Decode[T]]],
        stamped_values: Callable[[T], tuple[float, float, float]],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        # Stamps and two values per message of a stamped topic: the columns where they keep
        # the contract, the message-by-message rules (``decoders``, then ``stamped_values``:
        # t and the two values of a decoded sample) for the other rows; None when no row is
        # usable.
        raw = self._raw[topic]
        t, values, special = self._stamped(topic, columns, picked)
        keep = np.ones(t.size, dtype=bool)
        keep[special] = False
        for k, sample in self._by_rules(topic, special, decoders(_picked(raw, special))):
            t[k], values[k, 0], values[k, 1] = stamped_values(sample)
            keep[k] = True
        kept = _all_or(keep)
        return (_kept(t, kept), _kept(values, kept)) if keep.any() else None

    def _tip(self, topic: str) -> TimeSeries | None:
        raw = self._raw[topic]
        if not len(raw):
            return None
        # PointStamped: point.x = l, point.y = u(t, l) (conversions.tip_values).
        rows = self._stamped_rows(topic, cdr.point_stamped_columns(raw), (0, 1),
                                  conversions.tip_decoders,
                                  lambda tip: (tip.t, tip.length, tip.deflection))
        return None if rows is None else TimeSeries(rows[0], rows[1][:, 1])

    def _wrench(self, topic: str) -> WrenchSeries | None:
        raw = self._raw[topic]
        if not len(raw):
            return None
        # WrenchStamped: torque.z = EI u''(t,0), force.y = EI u'''(t,0) (root_wrench_values).
        rows = self._stamped_rows(topic, cdr.wrench_stamped_columns(raw), (5, 1),
                                  conversions.root_wrench_decoders,
                                  lambda wrench: (wrench.t, wrench.moment, wrench.shear))
        if rows is None:
            return None
        t, values = rows
        return WrenchSeries(t=t, moment=values[:, 0], shear=values[:, 1])

    def _beam(self, topic: str) -> BeamSeries | None:
        # A one-layout topic as columns (without one layout: message by message). Its rows
        # that are not finite break the rules of `beam_cloud_arrays` (NaN): counted.
        raw = self._raw[topic]
        columns = conversions.beam_cloud_columns(raw)
        if columns is None:
            return _beam_series(self._good(topic, conversions.beam_cloud_decoders(raw)))
        keep = columns.finite
        if not keep.all():
            self.bad_messages[topic] += int(keep.size - np.count_nonzero(keep))
        if not keep.any():
            return None
        # The checks of `_beam_series` on the columns: r must not change within the bag.
        kept = _all_or(keep)
        t, r = _kept(columns.t, kept), _kept(columns.r, kept)
        moved = np.flatnonzero(~cdr.rows_all(r == r[0]))
        if moved.size:
            msg = f'beam sample points change within the bag (at t = {t[moved[0]]:.6f} s)'
            raise BagError(msg)
        return BeamSeries(t=t, r=r[0].copy(), u=_kept(columns.u, kept),
                          u_dot=_kept(columns.u_dot, kept))

    def online_start(self, joint_t: NDArray[np.float64]) -> OnlineStart | None:
        """Return the online estimate of the first control message at a joint stamp.

        ``joint_t`` are the usable joint samples' stamps [s].

        Its entries must be the joints and then ``beam_mode_1..N`` with finite values; a
        message that breaks that (or is not a JointState of one layout) is passed over.
        Usually the first message matches, so the topic is not decoded as a whole.
        """
        raw = self._raw[ESTIMATE_CONTROL]
        for k in range(len(raw)):
            fields = cdr.parse_joint_state(_message(raw, k))
            if fields is None:
                continue
            t = (fields.sec * 1_000_000_000 + fields.nanosec) / NS_PER_S  # as the joint stamps
            index = int(np.searchsorted(joint_t, t))
            n_modes = len(fields.names) - len(self.joints)
            values = (fields.position, fields.velocity, fields.effort[:len(self.joints)])
            if (index == joint_t.size or joint_t[index] != t or n_modes < 1
                    or fields.names != entry_names(self.joints, n_modes)
                    or any(v.size != len(fields.names) for v in values[:2])
                    or not all(np.isfinite(v).all() for v in values)):
                continue
            j = len(self.joints)
            position, velocity = fields.position.copy(), fields.velocity.copy()
            return OnlineStart(index, ControlEstimate(
                t=t, theta=position[:j], dtheta=velocity[:j], q=position[j:],
                dq=velocity[j:], joint_load=fields.effort[:j].copy()))
        return None

    def series(self, path: str | Path) -> RunSeries:
        measurement = self._measurement()
        if measurement is None:
            msg = f'{path}: no usable {MEASUREMENT} sample'
            raise BagError(msg)
        beams = {topic: self._beam(topic) for topic in (TRUTH_BEAM, ESTIMATE_BEAM)}
        tips = {topic: self._tip(topic) for topic in (TRUTH_TIP, ESTIMATE_TIP)}
        wrenches = {topic: self._wrench(topic) for topic in (TRUTH_WRENCH, ESTIMATE_WRENCH)}
        return RunSeries(
            joint_names=self.joints,
            joints=measurement,
            command=self._command(),
            estimate_joints=self._joints(ESTIMATE_JOINTS),
            truth_beam=beams[TRUTH_BEAM],
            estimate_beam=beams[ESTIMATE_BEAM],
            truth_tip=tips[TRUTH_TIP],
            estimate_tip=tips[ESTIMATE_TIP],
            truth_wrench=wrenches[TRUTH_WRENCH],
            estimate_wrench=wrenches[ESTIMATE_WRENCH],
            truth_joints=self._joints(TRUTH_JOINTS),
        )


_EMPTY = np.empty(0)


class _JointRows:
    """A JointState topic as columns in model joint order (bulk-read where the layout allows).

    Row k is message k. The rows in ``special`` (a topic without one layout: all of them)
    are not filled in yet: they take the message-by-message rules of
    `conversions.joint_state_decoders`, and `take` stores what those give.
    """

    def __init__(self, t: NDArray[np.float64], position: NDArray[np.float64],
                 velocity: NDArray[np.float64], effort: NDArray[np.float64],
                 special: NDArray[np.intp]) -> None:
        self.count = t.size
        self.t, self.position, self.velocity, self.effort = t, position, velocity, effort
        self.special = special
        # Rows whose velocity / effort came out None (empty, or all NaN by the rules).
        self._missing = {name: np.full(self.count, block.shape[1] == 0)
                         for name, block in (('velocity', velocity), ('effort', effort))}

    @classmethod
    def read(cls, raw: cdr.Messages, joints: tuple[str, ...]) -> _JointRows:
        count, n = len(raw), len(joints)
        columns = cdr.joint_state_columns(raw) if count else None
        index = None if columns is None else _joint_order(columns.names, joints)
        if columns is None or index is None:
            # No single layout, or the names break the rules: every message by the rules.
            full = np.zeros((count, n))
            return cls(np.zeros(count), full, full.copy(), full.copy(), np.arange(count))
        width = len(columns.names)
        fields = []
        for values in (columns.velocity, columns.effort):
            # Full (a value per name) or empty (None); anything else takes the rules.
            fields.append(values[:, index] if values.shape[1] == width else np.zeros((count, 0)))
        velocity, effort = fields
        clean = (columns.velocity.shape[1] in (0, width)
                 and columns.effort.shape[1] in (0, width) and columns.position.shape[1] == width)
        position = columns.position[:, index] if clean else np.zeros((count, n))
        if not clean:
            return cls(np.zeros(count), position, np.zeros((count, n)), np.zeros((count, n)),
                       np.arange(count))
        finite = cdr.finite_rows(position, velocity, effort)
        return cls(columns.stamp_ns / NS_PER_S, position, velocity, effort,
                   np.flatnonzero(~finite))

    def missing_block(self, carried: tuple[str, ...]) -> str | None:
        """Why the bulk-read rows break the rule of `_carried` (None: they carry them all)."""
        for name in carried:
            if getattr(self, name).shape[1] == 0:
                return _missing_text(name)
        return None

    def take(self, k: int, sample: conversions.JointSample) -> None:
        """Store the sample the rules gave for message k."""
        self.t[k] = sample.t
        self.position[k] = sample.position
        for name, values in (('velocity', sample.velocity), ('effort', sample.effort)):
            block = getattr(self, name)
            if values is None or block.shape[1] == 0:
                self._missing[name][k] = True
            else:
                block[k] = values

    def series(self, keep: NDArray[np.bool_]) -> JointSeries:
        """Return the kept rows; a field missing in any kept row is None for the whole series.

        (A velocity missing in some messages cannot be filled in honestly; the observer then
        estimates θ̇ throughout.)
        """
        kept = _all_or(keep)
        velocity = (None if _kept(self._missing['velocity'], kept).any()
                    else _kept(self.velocity, kept))
        effort = None if _kept(self._missing['effort'], kept).any() else _kept(self.effort, kept)
        return JointSeries(_kept(self.t, kept), _kept(self.position, kept), velocity, effort)


def _carried(rows: _JointRows, samples: list[conversions.JointSample | None]
             ) -> tuple[str, ...]:
    # The optional fields (velocity, effort) that at least half of the decodable samples
    # carry: the topic has them, and a sample without one is a bad sample. A field most
    # samples lack (a driver without velocities) is no field of the topic's.
    bulk = rows.count - len(samples)
    decoded = [sample for sample in samples if sample is not None]
    voters = bulk + len(decoded)
    carried = []
    for name in ('velocity', 'effort'):
        present = (bulk if getattr(rows, name).shape[1] else 0) + sum(
            getattr(sample, name) is not None for sample in decoded)
        if present and 2 * present >= voters:
            carried.append(name)
    return tuple(carried)


def _missing_text(name: str) -> str:
    return f'no {name} (empty or all NaN) where most samples have one'


def _kept(values: NDArray[G], keep: NDArray[np.bool_] | None) -> NDArray[G]:
    # values[keep], C-ordered as a masked copy is (the layout the series always had); keep
    # None: every row (a recorded topic's usual case), the (fresh, unshared) values
    # themselves where already C-ordered, else one contiguous copy (≈ 0.3 ms less than the
    # mask for 10 k joint samples of 3 values).
    return np.ascontiguousarray(values) if keep is None else values[keep]


def _all_or(keep: NDArray[np.bool_]) -> NDArray[np.bool_] | None:
    # keep, or None when it keeps every row (for `_kept`).
    return None if keep.all() else keep


def _message(raw: cdr.Messages, k: int) -> bytes | memoryview:
    # Message k of a topic as bytes (an array's row copied).
    return raw[k].tobytes() if isinstance(raw, np.ndarray) else raw[k]


def _picked(raw: cdr.Messages, rows: list[int] | NDArray[np.intp]) -> cdr.Messages:
    # The messages ``rows`` of a topic (an array's rows as an array).
    if isinstance(raw, np.ndarray):
        picked: cdr.Messages = raw[np.asarray(rows, dtype=np.intp)]
        return picked
    return [raw[k] for k in rows]


def _joint_order(names: tuple[str, ...], joints: tuple[str, ...]) -> NDArray[np.intp] | None:
    # Column of each model joint when every joint is named exactly once (extras allowed);
    # None otherwise (the rules then say which joint is missing or repeated).
    if len(set(names)) != len(names) or not set(joints) <= set(names):
        return None
    return np.array([names.index(joint) for joint in joints], dtype=np.intp)


def _beam_series(fields: list[conversions.BeamField]) -> BeamSeries | None:
    if not fields:
        return None
    r = fields[0].r
    same = [f.r.shape == r.shape for f in fields]
    if all(same):
        same = (np.array([f.r for f in fields]) == r).all(axis=1).tolist()
    if not all(same):
        f = fields[same.index(False)]
        msg = f'beam sample points change within the bag (at t = {f.t:.6f} s)'
        raise BagError(msg)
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
    """Build the offline estimate messages (t_ns, topic, msg) with the contract's builders."""
    out: list[tuple[int, str, Any]] = []
    joints = offline.estimate_joints
    if joints is not None:
        for k, t in enumerate(joints.t):
            velocity = None if joints.velocity is None else joints.velocity[k]
            msg = conversions.joint_state_msg(t, offline.joint_names, joints.position[k], velocity)
            out.append((conversions.seconds_to_ns(t), OFFLINE_PREFIX + 'joint_states', msg))
    beam = offline.estimate_beam
    if beam is not None:
        for k, t in enumerate(beam.t):
            msg = conversions.beam_cloud_msg(t, beam.r, beam.u[k], beam.u_dot[k])
            out.append((conversions.seconds_to_ns(t), OFFLINE_PREFIX + 'beam', msg))
    tip = offline.estimate_tip
    if tip is not None:
        length = float(beam.r[-1]) if beam is not None else float('nan')
        for t, value in zip(tip.t, tip.values, strict=True):
            msg = conversions.tip_msg(t, length, float(value))
            out.append((conversions.seconds_to_ns(t), OFFLINE_PREFIX + 'tip', msg))
    wrench = offline.estimate_wrench
    if wrench is not None:
        for t, moment, shear in zip(wrench.t, wrench.moment, wrench.shear, strict=True):
            msg = conversions.root_wrench_msg(t, float(moment), float(shear))
            out.append((conversions.seconds_to_ns(t), OFFLINE_PREFIX + 'root_wrench', msg))
    out.sort(key=lambda item: item[0])
    return out


def write_with_estimates(
    source: str | Path, target: str | Path, offline: RunSeries, overwrite: bool = False
) -> dict[str, int]:
    """Copy a bag and add the offline estimates under ``/flexbeam/offline/estimate/``.

    Parameters
    ----------
    source : str | Path
        The recorded bag (directory or bare ``.mcap``).
    target : str | Path
        New bag directory (MCAP, zstd chunks, rosbag2 version 9).
    offline : RunSeries
        The run with offline estimates (`flexbeam_observer.evaluation.run_observer`).
    overwrite : bool
        Replace an existing ``target``.

    Returns
    -------
    dict[str, int]
        Messages written per topic.

    Notes
    -----
    Every message of the source is copied byte for byte at its log time, and its
    ``custom_data`` (the run's parameters). Topics of the contract keep the contract's QoS;
    other topics get the ROS default profile.
    """
    added = _offline_messages(offline)
    with BagReader(source) as reader, BagWriter(target, overwrite=overwrite) as writer:
        for key, value in reader.custom_data.items():
            writer.set_custom_data(key, value)
        present = reader.topics
        for topic, type_name in present.items():
            writer.add_topic(topic, type_name, _contract_qos(topic))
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


def _contract_qos(name: str) -> QosProfile:
    try:
        return topics.by_name(name).qos
    except KeyError:  # e.g. /flexbeam/truth/joint_states, /rosout
        return DEFAULT

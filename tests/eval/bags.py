"""Bags for the eval tests, written through the contract's builders and BagWriter."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.bag.writer import BagWriter
from flexbeam_observer.series import RunSeries

Transform = Callable[[str, Any], tuple[str, Any] | None]
"""Maps (topic, message) to a new (topic, message), or None to leave the message out."""


def write_series_bag(series: RunSeries, path: Path, storage: str = 'mcap') -> Path:
    """Record a RunSeries as a bag of the contract (what flexbeam sil records)."""
    msgs: list[tuple[int, str, Any]] = []
    names = series.joint_names
    j = series.joints
    for k, t in enumerate(j.t):
        vel = None if j.velocity is None else j.velocity[k]
        eff = None if j.effort is None else j.effort[k]
        msgs.append(
            (
                conversions.seconds_to_ns(t),
                '/joint_states',
                conversions.joint_state_msg(t, names, j.position[k], vel, eff),
            )
        )
    if series.command is not None:
        for t, tau in zip(series.command.t, series.command.values, strict=True):
            msgs.append(
                (
                    conversions.seconds_to_ns(t),
                    '/effort_controller/commands',
                    conversions.effort_command_msg(tau),
                )
            )
    e = series.estimate_joints
    if e is not None:
        for k, t in enumerate(e.t):
            vel = None if e.velocity is None else e.velocity[k]
            msgs.append(
                (
                    conversions.seconds_to_ns(t),
                    '/flexbeam/estimate/joint_states',
                    conversions.joint_state_msg(t, names, e.position[k], vel),
                )
            )
    for topic, beam in (
        ('/flexbeam/truth/beam', series.truth_beam),
        ('/flexbeam/estimate/beam', series.estimate_beam),
    ):
        if beam is not None:
            for k, t in enumerate(beam.t):
                msgs.append(
                    (
                        conversions.seconds_to_ns(t),
                        topic,
                        conversions.beam_cloud_msg(t, beam.r, beam.u[k], beam.u_dot[k]),
                    )
                )
    for topic, tip in (
        ('/flexbeam/truth/tip', series.truth_tip),
        ('/flexbeam/estimate/tip', series.estimate_tip),
    ):
        if tip is not None:
            for t, v in zip(tip.t, tip.values, strict=True):
                msgs.append(
                    (conversions.seconds_to_ns(t), topic, conversions.tip_msg(t, 1.0, float(v)))
                )
    for topic, w in (
        ('/flexbeam/truth/root_wrench', series.truth_wrench),
        ('/flexbeam/estimate/root_wrench', series.estimate_wrench),
    ):
        if w is not None:
            for t, m, s in zip(w.t, w.moment, w.shear, strict=True):
                msgs.append(
                    (
                        conversions.seconds_to_ns(t),
                        topic,
                        conversions.root_wrench_msg(t, float(m), float(s)),
                    )
                )
    msgs.sort(key=lambda item: item[0])
    with BagWriter(path, storage=storage) as writer:
        for topic in sorted({m[1] for m in msgs}):
            contract = topics.by_name(topic)
            writer.add_topic(topic, contract.type, contract.qos)
        for t_ns, topic, msg in msgs:
            writer.write(topic, t_ns, msg)
    return path


def rewrite_bag(
    source: Path,
    target: Path,
    transform: Transform | None = None,
    storage: str = 'mcap',
    until_s: float | None = None,
) -> Path:
    """Copy a bag message by message through ``transform`` (e.g. reorder joints).

    Messages logged more than ``until_s`` seconds after the start are left out;
    ``custom_data`` (the parameters flexbeam sil stored) is copied.
    """
    with BagReader(source) as reader:
        types = reader.topics
        custom = reader.custom_data
        end = None if until_s is None else reader.start_ns + round(until_s * 1e9)
        out = []
        for topic, t_ns, msg in reader.messages(list(types)):
            if end is not None and t_ns > end:
                break
            item = (topic, msg) if transform is None else transform(topic, msg)
            if item is not None:
                out.append((t_ns, item[0], item[1], types[topic]))
    with BagWriter(target, storage=storage, compress=storage == 'mcap') as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        added: set[str] = set()
        for _, topic, _, type_name in out:
            if topic not in added:
                writer.add_topic(topic, type_name)
                added.add(topic)
        for t_ns, topic, msg, _ in out:
            writer.write(topic, t_ns, msg)
    return target

"""Recording of the embedded closed loop to a rosbag2 bag, one topic of the contract each.

Full-rate topics every control period, field topics every ``field_stride`` periods: one typed
message at a time (:meth:`Recorder.write`, built as the nodes build theirs), or many periods
at once (:meth:`Recorder.write_block`, the same bytes as :mod:`flexbeam_msgs_py.bag.cdr_rows`
rows), streamed (:class:`flexbeam_msgs_py.bag.writer.BagWriter`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.writer import PARAMETERS_KEY, BagWriter
from flexbeam_msgs_py.errors import BagError

FloatArray = NDArray[np.float64]
ByteRows = NDArray[np.uint8]



def field_stride(rate_hz: float, field_rate_hz: float) -> int:
    """Control periods between two field samples: round(sim.rate_hz / sim.field_rate_hz) ≥ 1."""
    return max(1, round(rate_hz / field_rate_hz))


#: ``/flexbeam/truth/joint_states`` as a topic for :meth:`Recorder.write_block` (recorded only
#: with ``truth_joint_states``; not in the contract's ``topics.TOPICS``).
TRUTH_JOINT_STATES_TOPIC = topics.Topic(
    'flexbeam/truth/joint_states', topics.JOINT_STATES.type, topics.JOINT_STATES.qos, 'full',
    'true θ as position, θ̇ as velocity, τ applied as effort (runs with measurement faults)')


class Recorder:
    """The bag of one ``flexbeam sil`` run.

    ``parameters_yaml`` (the run's params file) goes into ``custom_data``;
    ``truth_joint_states`` also records ``/flexbeam/truth/joint_states`` (true θ, θ̇, applied
    τ), for runs whose ``/joint_states`` carries faulty sensor data.
    """

    #: Recorded topic of the true joint states under measurement faults.
    TRUTH_JOINT_STATES = '/flexbeam/truth/joint_states'

    def __init__(self, path: str | Path, *, overwrite: bool, joints: Sequence[str],
                 parameters_yaml: str, truth_joint_states: bool = False) -> None:
        self.bag = BagWriter(path, overwrite=overwrite)
        self.path: Path = self.bag.path
        self.joints = tuple(joints)
        self.truth_joint_states = truth_joint_states
        recorded = (*topics.TOPICS, *((TRUTH_JOINT_STATES_TOPIC,) if truth_joint_states else ()))
        # Keyed by the (relative) name: a str caches its hash, a frozen Topic recomputes it.
        self._names = {topic.name: topics.absolute(topic.name) for topic in recorded}
        for topic in recorded:
            self.bag.add_topic(self._names[topic.name], topic.type, topic.qos)
        self.bag.set_custom_data(PARAMETERS_KEY, parameters_yaml)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return dict(self.bag.counts)

    def write(self, topic: topics.Topic, t: float, msg: Any) -> None:
        """Write a message of ``topic.type`` at receive time t [s] (its stamp, simulation time)."""
        self.bag.write(self._names[topic.name], conversions.seconds_to_ns(t), msg)

    def write_block(self, entries: Sequence[tuple[topics.Topic, FloatArray, ByteRows]]) -> None:
        """Write the messages of many periods at once, merged by time (stable).

        ``entries``: (topic or :data:`TRUTH_JOINT_STATES_TOPIC`, stamps t [s] (K,), the K
        messages as `flexbeam_msgs_py.bag.cdr_rows` rows). Listed in the runner's per-period
        order, the bag holds exactly what :meth:`write` period by period writes.
        """
        # Entries given one stamps array share one converted array.
        converted: dict[int, NDArray[np.int64]] = {}
        block = []
        for topic, t, rows in entries:
            if topic.name not in self._names:
                raise BagError(f'bag {self.path}: topic {topic.name} is not recorded '
                               '(truth joint states need truth_joint_states=True)')
            t_ns = converted.get(id(t))
            if t_ns is None:
                t_ns = converted[id(t)] = conversions.seconds_to_ns_array(t)
            block.append((self._names[topic.name], t_ns, rows))
        self.bag.write_block(block)

    def write_truth_joint_state(self, t: float, theta: FloatArray, dtheta: FloatArray,
                                tau: FloatArray) -> None:
        """Write the true joint state on ``/flexbeam/truth/joint_states``."""
        self.bag.write(self.TRUTH_JOINT_STATES, conversions.seconds_to_ns(t),
                       conversions.joint_state_msg(t, self.joints, theta, dtheta, tau))

    def close(self) -> None:
        """Finish the bag (MCAP summary, metadata.yaml); idempotent."""
        self.bag.close()

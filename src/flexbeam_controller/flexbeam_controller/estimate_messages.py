"""Pairing of the controller node's inputs: a sample and its estimate, by stamp.

ROS 2 does not order messages across topics, so a ``/joint_states`` sample and the
``/flexbeam/estimate/control`` message of the same sample time are paired by stamp (ROS-free).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any


class StampSync:
    """Collect one message per topic of a stamp; at most ``keep`` stamps wait (older: lost)."""

    def __init__(self, topics: tuple[str, ...], keep: int = 32) -> None:
        self._topics = frozenset(topics)
        self._keep = keep
        self._pending: OrderedDict[int, dict[str, Any]] = OrderedDict()

    def add(self, topic: str, stamp_ns: int, value: Any) -> dict[str, Any] | None:
        """Add one message; return the complete set of its stamp, or None while incomplete."""
        entry = self._pending.setdefault(stamp_ns, {})
        entry[topic] = value
        if self._topics <= entry.keys():
            for older in [s for s in self._pending if s <= stamp_ns]:
                del self._pending[older]
            return entry
        while len(self._pending) > self._keep:
            self._pending.popitem(last=False)
        return None

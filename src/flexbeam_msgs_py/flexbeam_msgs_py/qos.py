"""QoS profiles of the topic contract, as plain data (docs/ros2.md).

Every topic uses the ROS 2 default (reliable, volatile, keep last 10), ``/clock`` keep last 1
(reliable matches rclpy's own best-effort ``/clock`` reader too). They convert to rosbags'
``Qos`` and to an rclpy ``QoSProfile``, importing each library only when called.
"""

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from rosbags.interfaces import Qos

#: rmw's "infinite" duration as the middleware reports it: (sec, nanosec).
INFINITE_DURATION = (9223372036, 854775807)


@dataclass(frozen=True)
class QosProfile:
    """A QoS profile in ROS 2 terms: keep last ``depth``, reliability and durability."""

    depth: int
    reliability: Literal['reliable', 'best_effort'] = 'reliable'
    durability: Literal['volatile', 'transient_local'] = 'volatile'

    def to_rosbags(self) -> 'Qos':
        """Return the rosbags ``Qos`` stored in a bag's ``offered_qos_profiles``."""
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        infinite = QosTime(*INFINITE_DURATION)
        return Qos(
            QosHistory.KEEP_LAST,
            self.depth,
            QosReliability[self.reliability.upper()],
            QosDurability[self.durability.upper()],
            infinite,
            infinite,
            QosLiveliness.AUTOMATIC,
            infinite,
            False,
        )

    def to_rclpy(self) -> Any:
        """Return an ``rclpy.qos.QoSProfile`` (needs ROS 2; imported only here)."""
        from rclpy.qos import (
            DurabilityPolicy,
            HistoryPolicy,
            QoSProfile,
            ReliabilityPolicy,
        )

        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy[self.reliability.upper()],
            durability=DurabilityPolicy[self.durability.upper()],
        )


#: rmw ``qos_profile_default``: keep last 10, reliable, volatile.
DEFAULT = QosProfile(depth=10)
#: ``/clock``: only the newest time matters.
CLOCK = QosProfile(depth=1)

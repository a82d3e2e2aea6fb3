"""``ros2 run flexbeam_controller observer_controller``: observer and controller in one node.

Wiring only, over the two nodes' own code paths (`flexbeam_observer.observer_node.ObserverNode`,
`flexbeam_controller.controller_node.ControllerNode`) on one `FlexbeamNode` and one design model.
Per ``/joint_states`` sample: the observer update, the law, the command, then the estimate topics
(``/flexbeam/estimate/control`` only when something reads it). One callback and publication less
per period than the three-node layout; the same commands, bit for bit.
"""

from typing import Any

from flexbeam_controller.controller_node import LIVE_PARAMETERS as CONTROLLER_PARAMETERS
from flexbeam_controller.controller_node import ControllerNode
from flexbeam_msgs_py.control_message import ControlEstimate
from flexbeam_msgs_py.conversions import stamp_to_ns
from flexbeam_msgs_py.node.common import FlexbeamNode, run
from flexbeam_msgs_py.params.schema import Parameters
from flexbeam_msgs_py.topics import JOINT_STATES
from flexbeam_observer.observer_node import LIVE_PARAMETERS as OBSERVER_PARAMETERS
from flexbeam_observer.observer_node import ObserverNode
from flexbeam_sim.model import compiled

#: Parameters the combined node applies while running: the observer's and the controller's.
LIVE_PARAMETERS = OBSERVER_PARAMETERS + CONTROLLER_PARAMETERS


class ObserverControllerNode:
    """The observer and the controller on one node: one callback per ``/joint_states`` sample."""

    def __init__(self) -> None:
        self.base = FlexbeamNode('observer_controller', LIVE_PARAMETERS, self._on_update,
                                 compiled=compiled.available())
        self.observer = ObserverNode(self.base)
        self.controller = ControllerNode(self.base, self.observer.model)
        self.base.subscribe(JOINT_STATES, self._on_joint_states)

    def _on_update(self, params: Parameters, changed: frozenset[str]) -> None:
        if changed & set(OBSERVER_PARAMETERS):
            self.observer.on_update(params, changed)
        if changed & set(CONTROLLER_PARAMETERS):
            self.controller.on_update(params, changed)

    def _on_joint_states(self, msg: Any) -> None:
        observed = self.observer.observe(msg)
        if observed is None:
            return
        sample, estimate = observed
        stamp = stamp_to_ns(msg.header.stamp)
        self.controller.measured(sample, stamp)
        if estimate is None:
            return
        self.controller.estimated(stamp, ControlEstimate(
            t=estimate.t, theta=estimate.theta, dtheta=estimate.dtheta, q=estimate.q,
            dq=estimate.dq, joint_load=estimate.joint_load))
        self.observer.publish(estimate, msg.header.stamp)

    def summary(self) -> str:
        """Return the run in a line: the observer's, then the commands and any growth."""
        return (f'{self.observer.summary()}; {self.controller.answers()}'
                f'{self.controller.growth_summary()}')


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C (``ros2 run flexbeam_controller observer_controller ...``)."""
    return run(ObserverControllerNode, args)

"""``ros2 run flexbeam_controller controller``: the controller of eq. 51 as a ROS 2 node.

Wiring only: `flexbeam_controller.controller.Controller` on the observer's design model, fed
the ``/flexbeam/estimate/control`` message paired with its ``/joint_states`` sample by stamp
(`flexbeam_controller.estimate_messages.StampSync`). One command on ``/effort_controller/commands``
per sample, the k3 loop solved for the previous sample's effort. The watchdog
(`flexbeam_msgs_py.node.pacing.Watchdog`) works on sample time: an estimate older than
``controller.timeout`` gives G(θ) only, as does a steady-clock timer after `SILENCE_TIMEOUT`
without a command (docs/robustness.md). Without θ̇ in JointState the observer's dθ̂/dt stands
in for it. Gains, target, limits, k3 form and timeout are live.
"""

from typing import Any

import numpy as np

from flexbeam_controller.controller import Controller
from flexbeam_controller.estimate_messages import StampSync
from flexbeam_controller.growth import TIP_FLOOR_M, GrowthDetector
from flexbeam_msgs_py.control_message import ControlEstimate, control_arrays
from flexbeam_msgs_py.conversions import (
    JointSample,
    effort_command_msg,
    joint_state_arrays,
    stamp_to_ns,
)
from flexbeam_msgs_py.node.common import FlexbeamNode, run
from flexbeam_msgs_py.node.pacing import SILENCE_TIMEOUT, Watchdog
from flexbeam_msgs_py.params.schema import Parameters
from flexbeam_msgs_py.topics import EFFORT_COMMAND, ESTIMATE_CONTROL, JOINT_STATES
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled

#: Parameters the controller node applies while running.
LIVE_PARAMETERS = (
    'controller.target_positions',
    'controller.k1',
    'controller.k2',
    'controller.k3',
    'controller.k3_form',
    'controller.torque_limits',
    'controller.timeout',
)

_MEASURED, _ESTIMATE = 'measured', 'estimate'


class ControllerNode:
    """The controller node: one command per measured sample, eq. 51 or the watchdog's G(θ).

    ``base``: a node shared with the observer (`flexbeam_controller.observer_controller_node`,
    which calls `measured` and `estimated` itself); default a node ``controller`` of its own with
    the two subscriptions. ``model``: the observer's design model, if already built.
    """

    def __init__(self, base: FlexbeamNode | None = None,
                 model: ArmBeamModel | None = None) -> None:
        self.base = base or FlexbeamNode('controller', LIVE_PARAMETERS, self.on_update,
                                         compiled=compiled.available())
        params = self.base.params
        self.model = model or ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
        self.controller = Controller(self.model, params)
        self.joints = tuple(params['joints'])
        self.watchdog = Watchdog(float(params['controller.timeout']))
        self.sync = StampSync((_MEASURED, _ESTIMATE))
        # û(t,l) = φ(l)·q̂: the mode shapes' values at the tip, once (growth watch per estimate).
        self.tip_shape = self.model.shape_matrix(np.array([self.model.params.beam_length]))[0]
        self.growth = GrowthDetector(TIP_FLOOR_M)
        self.answered_ns = -1
        self.armed = False
        self.last_effort: np.ndarray | None = None
        self.last_theta: np.ndarray | None = None
        self.last_stamp = -1
        self.last_command_at = -np.inf
        self.law_commands = 0
        self.gravity_commands = 0
        self.guard = self.base.guard(JOINT_STATES.name, {'position': 3, 'velocity': 3},
                                     frozenset({'velocity'}))
        self.guard_estimate = self.base.guard(ESTIMATE_CONTROL.name, {})
        self.pub_command = self.base.publisher(EFFORT_COMMAND)
        if base is None:
            self.base.subscribe(JOINT_STATES, self._on_joint_states)
            self.base.subscribe(ESTIMATE_CONTROL, self._on_estimate)
        self.timer = self.base.node.create_timer(
            0.5 * float(params['controller.timeout']), self._on_watchdog_timer,
            clock=self.base.steady)

    def on_update(self, params: Parameters, changed: frozenset[str]) -> None:
        """Apply run-time parameter changes (`LIVE_PARAMETERS`)."""
        counts = (self.controller.saturation_count, self.controller.nonfinite_count)
        self.controller = Controller(self.model, params)
        self.controller.saturation_count, self.controller.nonfinite_count = counts
        self.watchdog.timeout = float(params['controller.timeout'])

    def _on_joint_states(self, msg: Any) -> None:
        sample = self.guard.convert(lambda: joint_state_arrays(msg, self.joints))
        if sample is None:
            return
        velocity = np.empty(0) if sample.velocity is None else sample.velocity
        if self.guard.admit(sample.t, position=sample.position, velocity=velocity).usable:
            self.measured(sample, stamp_to_ns(msg.header.stamp))

    def measured(self, sample: JointSample, stamp: int) -> None:
        """Take a checked sample (θ, θ̇) of ``stamp`` [ns]; answer it if due (G(θ) or eq. 51)."""
        self.last_theta = sample.position
        self.last_stamp = stamp
        if not self.armed:
            self.watchdog.feed(sample.t)  # the timeout counts from the first sample
            self.last_command_at = self.base.steady_seconds()  # and the timer's too
            self.armed = True
        # F̂ of the estimate of this sample was computed with the torque held before it: the
        # effort of the previous sample (this one's at the first), as the embedded runner has it.
        used = sample.effort if self.last_effort is None else self.last_effort
        self.last_effort = sample.effort
        if self.watchdog.expired(sample.t):
            self._publish_gravity(stamp, sample.position)
        # Queued even when answered: its estimate, when it comes, feeds the watchdog, so the
        # law resumes at the next sample (issue 14: the watchdog latched without it).
        self._try(stamp, self.sync.add(_MEASURED, stamp, (sample, used)))

    def _on_estimate(self, msg: Any) -> None:
        estimate = self.guard_estimate.convert(
            lambda: control_arrays(msg, self.joints, self.model.n_modes))
        if estimate is not None and self.guard_estimate.admit(estimate.t).usable:
            self.estimated(stamp_to_ns(msg.header.stamp), estimate)

    def estimated(self, stamp: int, estimate: ControlEstimate) -> None:
        """Take the estimate of ``stamp`` [ns]; answer if due; watch |û(t,l)| for growth."""
        event = self.growth.update(estimate.t, abs(float(self.tip_shape @ estimate.q)))
        if event is not None:
            self.base.logger.warning(event.message('|û(t,l)|', 'm'))
        self._try(stamp, self.sync.add(_ESTIMATE, stamp, estimate))

    def _try(self, stamp: int, complete: dict[str, Any] | None) -> None:
        if complete is None:
            return
        measured, used = complete[_MEASURED]
        if self.watchdog.stale:
            self.base.logger.info(f'estimate at {measured.t:.3f} s: eq. 51 resumed')
        self.watchdog.feed(measured.t)
        if stamp <= self.answered_ns:
            return
        estimate: ControlEstimate = complete[_ESTIMATE]
        rate = measured.velocity if measured.velocity is not None else estimate.dtheta
        tau = self.controller.torque(estimate, measured.position, rate, t=measured.t,
                                     estimate_torque=used)
        self.law_commands += 1
        self._publish(stamp, tau)

    def summary(self) -> str:
        """Return the run in a line: samples received, answered by the law and by G(θ) only."""
        return (f'{self.guard.accepted + self.guard.dropped} samples received, '
                f'{self.answers()}, {self.guard.dropped} dropped{self.growth_summary()}')

    def answers(self) -> str:
        """Return the commands sent so far: by eq. 51 and by the watchdog's G(θ)."""
        return (f'{self.law_commands} answered by eq. 51, {self.gravity_commands} by G(θ) only '
                '(watchdog)')

    def growth_summary(self) -> str:
        """Return '; sustained growth of |û(t,l)| from t = … s' once detected, else ''."""
        event = self.growth.event
        if event is None:
            return ''
        return (f'; sustained growth of |û(t,l)| from t = {event.onset_s:.4g} s (detected at '
                f'{event.detected_s:.4g} s)')

    def _publish_gravity(self, stamp: int, theta: np.ndarray) -> None:
        limits = self.controller.limits
        tau = np.clip(self.controller.gravity_torque(theta), -limits, limits)
        self.base.logger.warning(
            f'no estimate newer than controller.timeout = {self.watchdog.timeout} s: '
            'publishing the gravity torque G(θ) only', throttle_duration_sec=1.0)
        self.gravity_commands += 1
        self._publish(stamp, tau)

    def _publish(self, stamp: int, tau: np.ndarray) -> None:
        self.answered_ns = max(self.answered_ns, stamp)
        self.last_command_at = self.base.steady_seconds()
        self.pub_command.publish(effort_command_msg(tau))

    def _on_watchdog_timer(self) -> None:
        # Steady time: it must fire when nothing comes at all, also when /clock stops.
        now = self.base.steady_seconds()
        if self.last_theta is None or now - self.last_command_at <= SILENCE_TIMEOUT:
            return
        self.watchdog.expire()
        self._publish_gravity(max(self.answered_ns, self.last_stamp), self.last_theta)


def main(args: list[str] | None = None) -> int:
    """Run the controller node until Ctrl-C (``ros2 run flexbeam_controller controller ...``)."""
    return run(ControllerNode, args)

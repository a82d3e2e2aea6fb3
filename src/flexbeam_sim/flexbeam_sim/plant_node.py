"""``ros2 run flexbeam_sim plant``: the simulated arm + beam as a ROS 2 node.

Wiring only: `flexbeam_sim.plant.Plant`, `flexbeam_sim.faults.FaultPipeline` and the pacing of
`flexbeam_msgs_py.node.pacing.Pacer`. Per period k, as the embedded runner does: the last
command (before any, ``sim.no_command_torque``) through the actuator faults is held over
[t_k, t_{k+1}]; ``/joint_states``, ``/clock`` = t_k and, at the field rate, the truth topics
and marker go out (each while it has a matched reader); then the plant steps. Lockstep or paced
with at most ``sim.command_lag`` states unanswered (docs/ros2.md, "Timing"). A numerical
blow-up stops the node with the reason.
"""

from typing import Any

import numpy as np

from flexbeam_msgs_py.conversions import (
    BeamField,
    beam_cloud_msg,
    clock_msg,
    effort_command_array,
    joint_state_msg,
    root_wrench_msg,
    tip_msg,
)
from flexbeam_msgs_py.markers import BEAM_MARKERS, TRUTH, beam_markers
from flexbeam_msgs_py.node.common import FlexbeamNode, run
from flexbeam_msgs_py.node.pacing import LOCKSTEP_TICK, TICK_PERIOD, Pacer, PaceReport
from flexbeam_msgs_py.params.schema import Parameters
from flexbeam_msgs_py.topics import (
    CLOCK_TOPIC,
    EFFORT_COMMAND,
    ESTIMATE_JOINT_STATES,
    JOINT_STATES,
    TRUTH_BEAM,
    TRUTH_ROOT_WRENCH,
    TRUTH_TIP,
    Topic,
    absolute,
)
from flexbeam_sim.faults import FaultPipeline
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.plant import Plant

#: Parameters the plant node applies while running.
LIVE_PARAMETERS = ('sim.real_time_factor',)

#: True θ, θ̇ and applied τ, published (as ``flexbeam sil`` records them) only with measurement
#: faults on, when ``/joint_states`` carries what the sensors deliver instead.
TRUTH_JOINT_STATES = Topic('flexbeam/truth/joint_states', JOINT_STATES.type, JOINT_STATES.qos,
                           'full', 'true θ, θ̇ and applied τ (measurement faults on)')


class PlantNode:
    """The plant node: a `Plant` stepped by a paced timer, its state published as messages."""

    def __init__(self) -> None:
        self.base = FlexbeamNode('plant', LIVE_PARAMETERS, self._on_update,
                                 compiled=compiled.available())
        params = self.base.params
        self.model = ArmBeamModel(ModelParams.from_parameters(params))
        self.plant = Plant.from_parameters(params, self.model)
        self.faults = FaultPipeline.from_parameters(params)
        self.joints = tuple(params['joints'])
        self.sample_points = np.linspace(
            0.0, self.model.params.beam_length, int(params['beam.sample_points']))
        rate = float(params['sim.rate_hz'])
        self.field_every = max(1, round(rate / float(params['sim.field_rate_hz'])))
        self.no_command = str(params['sim.no_command_torque'])
        self.command: np.ndarray | None = None
        self.pacer = Pacer(1.0 / rate, float(params['sim.real_time_factor']),
                           int(params['sim.command_lag']))
        self.created_at = self.base.steady_seconds()
        self.start_timeout = float(params['sim.start_timeout'])
        self.started = False
        self.report = PaceReport(self.pacer, 1.0 / rate, self.created_at)
        self.command_guard = self.base.guard(EFFORT_COMMAND.name, {'effort': 3})
        # /clock is absolute: rclpy's TimeSource subscribes to exactly '/clock'.
        self.pub_clock = self.base.publisher(CLOCK_TOPIC, absolute(CLOCK_TOPIC.name))
        self.pub_joints = self.base.publisher(JOINT_STATES)
        self.pub_beam = self.base.publisher(TRUTH_BEAM)
        self.pub_tip = self.base.publisher(TRUTH_TIP)
        self.pub_wrench = self.base.publisher(TRUTH_ROOT_WRENCH)
        self.pub_markers = self.base.publisher(BEAM_MARKERS)
        self.truth_publishers = (self.pub_beam, self.pub_tip, self.pub_wrench, self.pub_markers)
        self.pub_true_joints = (self.base.publisher(TRUTH_JOINT_STATES)
                                if self.faults.params.measurement_faults_on else None)
        self.sub_command = self.base.subscribe(EFFORT_COMMAND, self._on_command)
        self.timer = self._create_timer()

    def _create_timer(self) -> Any:
        # Paced: a 200 Hz tick steps the periods due. Lockstep: the command callback steps, the
        # timer only catches the start and a missing answer (each tick is a wake-up).
        period = LOCKSTEP_TICK if self.pacer.lockstep else TICK_PERIOD
        return self.base.node.create_timer(period, self._on_tick, clock=self.base.steady)

    def _on_update(self, params: Parameters, changed: frozenset[str]) -> None:
        if 'sim.real_time_factor' in changed:
            was_lockstep = self.pacer.lockstep
            self.pacer.set_real_time_factor(float(params['sim.real_time_factor']))
            if self.pacer.lockstep != was_lockstep:
                self.base.node.destroy_timer(self.timer)
                self.timer = self._create_timer()

    def _on_command(self, msg: Any) -> None:
        tau = self.command_guard.convert(lambda: effort_command_array(msg, 3))
        if tau is None or not self.command_guard.admit(None, effort=tau).usable:
            return
        self.command = np.asarray(tau, dtype=np.float64)
        if self.started:
            if not self.pacer.commands:
                self.report.restart(self.base.steady_seconds())
                self.base.logger.info(f'first command at t = {self.plant.t:.3f} s: the loop '
                                      'is closed')
            self.pacer.command_received()
            self._on_tick()

    def _ready(self, now: float) -> bool:
        # Its first state goes out once a controller and an observer are matched, or else a
        # volatile message is lost and the loop waits for answers (docs/ros2.md, "Timing").
        if self.started:
            return True
        present = [self.sub_command.get_publisher_count() > 0,
                   self.base.node.count_publishers(ESTIMATE_JOINT_STATES.name) > 0
                   and self.pub_joints.get_subscription_count() >= self._loop_nodes()]
        waited = now - self.created_at
        if all(present) or waited >= self.start_timeout:
            self.started = True
            if all(present):
                self.pacer.close_loop()
            else:
                missing = ' and no '.join(
                    name for name, there in zip(('controller', 'observer'), present, strict=True)
                    if not there)
                self.base.logger.info(f'no {missing} after sim.start_timeout = '
                                      f'{self.start_timeout} s: starting anyway')
        return self.started

    def _loop_nodes(self) -> int:
        # The nodes that write commands or estimates: each must read every state.
        node = self.base.node
        return len({(info.node_namespace, info.node_name)
                    for topic in (EFFORT_COMMAND, ESTIMATE_JOINT_STATES)
                    for info in node.get_publishers_info_by_topic(topic.name)})

    def _on_tick(self) -> None:
        now = self.base.steady_seconds()
        if not self._ready(now):
            return
        for _ in range(self.pacer.due(now)):
            self._period()
        line = self.report.line(now)
        if line is not None:
            self.base.logger.info(line)

    def summary(self) -> str:
        """Return the run in a line: periods, real-time factor achieved, waits for commands."""
        t, theta, _ = self.plant.measurement()
        return (f'{self.report.summary(self.base.steady_seconds())}; at t = {t:.6f} s '
                f'θ = [{", ".join(repr(float(v)) for v in theta)}] rad')

    def _held_torque(self) -> np.ndarray:
        if self.command is not None:
            return self.command
        if self.no_command == 'gravity':
            return np.asarray(self.model.G(self.plant.measurement()[1]), dtype=np.float64)
        return np.zeros(3)

    def _period(self) -> None:
        tau = self.faults.actuation.apply(self._held_torque())
        t, theta, dtheta = self.plant.measurement()
        sample = self.faults.measurement.sample(t, theta, dtheta, tau)
        # The state first: the observer and the controller work on it while the plant
        # publishes /clock and steps (in lockstep that is the loop's critical path).
        if sample is not None:
            self.pub_joints.publish(joint_state_msg(
                sample.t, self.joints, sample.position, sample.velocity, sample.effort))
        # Counted once it is out: a signal can shut the context down inside this callback, and
        # the next rclpy call then raises, so the count would miss the state a recorder has.
        self.pacer.published(sent=sample is not None)
        # The outputs nobody reads are not built (FlexbeamNode.wanted): no flexbeam node reads
        # /clock, and the truth topics are for viewers and the recorder.
        wanted = self.base.wanted
        if wanted(self.pub_clock):
            self.pub_clock.publish(clock_msg(t))
        if self.pub_true_joints is not None and wanted(self.pub_true_joints):
            self.pub_true_joints.publish(joint_state_msg(t, self.joints, theta, dtheta, tau))
        if round(t * self.plant.rate_hz) % self.field_every == 0 and any(
                wanted(pub) for pub in self.truth_publishers):
            self._publish_truth()
        self.plant.step(tau)

    def _publish_truth(self) -> None:
        truth = self.plant.truth(self.sample_points)
        self.pub_beam.publish(beam_cloud_msg(truth.t, self.sample_points, truth.u, truth.u_dot))
        self.pub_tip.publish(tip_msg(truth.t, float(self.sample_points[-1]), truth.tip))
        self.pub_wrench.publish(root_wrench_msg(truth.t, truth.root_moment, truth.root_shear))
        field = BeamField(t=truth.t, r=self.sample_points, u=truth.u, u_dot=truth.u_dot)
        self.pub_markers.publish(beam_markers(field, TRUTH))


def main(args: list[str] | None = None) -> int:
    """Run the plant node until Ctrl-C (``ros2 run flexbeam_sim plant --ros-args ...``)."""
    return run(PlantNode, args)

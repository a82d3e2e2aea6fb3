"""``ros2 run flexbeam_observer observer``: the observer of eqs. 22-25 as a ROS 2 node.

Wiring only: `flexbeam_observer.observer.Observer` on the observer's design model, its inputs
checked by `flexbeam_msgs_py.node.input_guard.InputGuard`. Input: ``/joint_states`` (joints by
name), τ from its effort or the last command (``observer.torque_source``); ``observer.kp``,
``observer.kd`` are live. Output, stamped with the sample's time: ``/flexbeam/estimate/control``
and ``/flexbeam/estimate/joint_states`` every sample, the root wrench, beam, tip and marker at
the field rate, each only while it has a matched reader (docs/ros2.md).
"""

from typing import Any

import numpy as np

from flexbeam_msgs_py.control_message import control_msg
from flexbeam_msgs_py.conversions import (
    BeamField,
    JointSample,
    beam_cloud_msg,
    effort_command_array,
    joint_state_arrays,
    joint_state_msg,
    root_wrench_msg,
    tip_msg,
)
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.markers import BEAM_MARKERS, ESTIMATE, beam_markers
from flexbeam_msgs_py.node.common import FlexbeamNode, run
from flexbeam_msgs_py.node.input_guard import Verdict
from flexbeam_msgs_py.params.schema import Parameters
from flexbeam_msgs_py.topics import (
    EFFORT_COMMAND,
    ESTIMATE_BEAM,
    ESTIMATE_CONTROL,
    ESTIMATE_JOINT_STATES,
    ESTIMATE_ROOT_WRENCH,
    ESTIMATE_TIP,
    JOINT_STATES,
)
from flexbeam_observer.estimate import Estimate
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled

#: Parameters the observer node applies while running.
LIVE_PARAMETERS = ('observer.kp', 'observer.kd')


class ObserverNode:
    """The observer node: one `Observer` updated by each accepted ``/joint_states`` sample."""

    def __init__(self, base: FlexbeamNode | None = None) -> None:
        # ``base``: a node shared with the controller (`flexbeam_controller.observer_controller`
        # subscribes to /joint_states itself and calls `observe`, `publish`).
        self.base = base or FlexbeamNode('observer', LIVE_PARAMETERS, self.on_update,
                                         compiled=compiled.available())
        params = self.base.params
        model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
        self.model = model
        self.observer = Observer(model, params)
        self.last_sample: tuple[np.ndarray, np.ndarray | None, np.ndarray] | None = None
        self.joints = tuple(params['joints'])
        self.use_effort = params['observer.torque_source'] == 'effort'
        self.sample_points = np.linspace(
            0.0, model.params.beam_length, int(params['beam.sample_points']))
        rate = float(params['sim.rate_hz'])
        self.rate = rate
        self.field_every = max(1, round(rate / float(params['sim.field_rate_hz'])))
        self.command = np.zeros(3)
        self.estimates = 0
        self.last_field_t: float | None = None
        lengths = {'position': 3, 'velocity': 3, 'effort': 3}
        self.guard = self.base.guard(JOINT_STATES.name, lengths, frozenset({'velocity'}))
        self.command_guard = self.base.guard(EFFORT_COMMAND.name, {'effort': 3})
        self.pub_control = self.base.publisher(ESTIMATE_CONTROL)
        self.pub_joints = self.base.publisher(ESTIMATE_JOINT_STATES)
        self.pub_wrench = self.base.publisher(ESTIMATE_ROOT_WRENCH)
        self.pub_beam = self.base.publisher(ESTIMATE_BEAM)
        self.pub_tip = self.base.publisher(ESTIMATE_TIP)
        self.pub_markers = self.base.publisher(BEAM_MARKERS)
        if base is None:
            self.base.subscribe(JOINT_STATES, self._on_joint_states)
        if not self.use_effort:
            self.base.subscribe(EFFORT_COMMAND, self._on_command)

    def on_update(self, params: Parameters, changed: frozenset[str]) -> None:
        """Apply run-time parameter changes (`LIVE_PARAMETERS`)."""
        # New injection gains kp, kd: a new observer that continues from the current state x̂
        # at the last sample, so the estimate does not restart.
        observer = Observer(self.model, params)
        if self.observer.initialised and self.last_sample is not None:
            theta, dtheta, tau = self.last_sample
            observer.reset(self.observer.t, self.observer.state, theta, dtheta, tau)
        self.observer = observer

    def _on_command(self, msg: Any) -> None:
        tau = self.command_guard.convert(lambda: effort_command_array(msg, 3))
        if tau is not None and self.command_guard.admit(None, effort=tau).usable:
            self.command = np.asarray(tau, dtype=np.float64)

    def _on_joint_states(self, msg: Any) -> None:
        observed = self.observe(msg)
        if observed is not None and observed[1] is not None:
            self.publish(observed[1], msg.header.stamp)

    def observe(self, msg: Any) -> tuple[JointSample, Estimate | None] | None:
        """Check one ``/joint_states`` message and update the observer with it.

        None when dropped; (sample, None) after a restart from it; else (sample, x̂(t_k)).
        """
        sample = self.guard.convert(lambda: joint_state_arrays(msg, self.joints))
        if sample is None:
            return None
        velocity = np.empty(0) if sample.velocity is None else sample.velocity
        if not self.use_effort:
            tau = self.command
            admission = self.guard.admit(sample.t, position=sample.position, velocity=velocity)
        elif sample.effort is None:
            self.guard.reject('malformed', 'JointState has no effort; with no effort '
                              'interface set observer.torque_source: command')
            return None
        else:
            tau = sample.effort
            admission = self.guard.admit(sample.t, position=sample.position, velocity=velocity,
                                         effort=tau)
        if admission.verdict is Verdict.DROP:
            return None
        try:
            if admission.verdict is Verdict.RESTART:
                self.observer.restart(sample.t, sample.position, sample.velocity, tau)
                self.last_sample = (sample.position, sample.velocity, tau)
                return sample, None
            estimate = self.observer.update(sample.t, sample.position, sample.velocity, tau)
        except MessageError as err:
            self.guard.reject('malformed', str(err))
            return None
        self.last_sample = (sample.position, sample.velocity, tau)
        notice = self.observer.take_notice()
        if notice is not None:
            self.base.logger.info(notice)
        return sample, estimate

    def summary(self) -> str:
        """Return the run in a line: samples received and answered with an estimate."""
        return (f'{self.guard.accepted + self.guard.dropped} samples received, '
                f'{self.estimates} answered with an estimate, {self.guard.dropped} dropped')

    def _field_due(self, t: float) -> bool:
        # Every 1/sim.field_rate_hz of sample time (half a period early, for round-off): every
        # field_every-th sample of a simulation; a driver's stamps need not sit on multiples.
        last = self.last_field_t
        if last is not None and last <= t < last + (self.field_every - 0.5) / self.rate:
            return False
        self.last_field_t = t
        return True

    def publish(self, estimate: Estimate, stamp: Any) -> None:
        """Publish the estimate topics of one sample, each only while it has a reader."""
        # Every output carries the sample's own stamp: a wall-time stamp (~1.8e9 s) has 238 ns
        # steps in float64, and the controller pairs estimate and sample by the exact stamp.
        t, wanted = estimate.t, self.base.wanted
        messages = []
        if wanted(self.pub_control):
            messages.append((self.pub_control, control_msg(
                t, self.joints, estimate.theta, estimate.dtheta, estimate.joint_load,
                estimate.q, estimate.dq)))
        if wanted(self.pub_joints):
            messages.append((self.pub_joints, joint_state_msg(t, self.joints, estimate.theta,
                                                              estimate.dtheta)))
        field = [pub for pub in (self.pub_wrench, self.pub_beam, self.pub_tip, self.pub_markers)
                 if wanted(pub)] if self._field_due(t) else []
        if field:
            r = self.sample_points
            u, u_dot = estimate.deflection(r), estimate.deflection_rate(r)
            markers = beam_markers(BeamField(t=t, r=r, u=u, u_dot=u_dot), ESTIMATE)
            for marker in markers.markers:
                marker.header.stamp = stamp
            messages += [(pub, message) for pub, message in (
                (self.pub_wrench, root_wrench_msg(t, estimate.root_moment, estimate.root_shear)),
                (self.pub_beam, beam_cloud_msg(t, r, u, u_dot)),
                (self.pub_tip, tip_msg(t, float(r[-1]), estimate.tip_deflection)),
                (self.pub_markers, markers)) if pub in field]
        self.estimates += 1
        for publisher, message in messages:
            if hasattr(message, 'header'):
                message.header.stamp = stamp
            publisher.publish(message)

def main(args: list[str] | None = None) -> int:
    """Run the observer node until Ctrl-C (``ros2 run flexbeam_observer observer ...``)."""
    return run(ObserverNode, args)

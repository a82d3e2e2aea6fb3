"""Time series of one run of the arm + beam system, as arrays (no messages, no bag).

A `RunSeries` holds what the message contract carries (docs/architecture.md, issue 4): the measured
joint states (θ, θ̇, τ applied), the torque command, the observer's estimates (θ̂, dθ̂/dt,
û(t,r), û(t,l), EI û''(t,0), EI û'''(t,0)) and, from a simulator or a wrist force/torque sensor,
the reference values of the beam. Every part but the joint states is optional. Times are in
seconds, from the message stamps.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import MessageError


@dataclass(frozen=True)
class TimeSeries:
    """Samples of a scalar or vector signal.

    Attributes
    ----------
    t : NDArray[np.float64]
        Sample times, shape (n,) [s].
    values : NDArray[np.float64]
        Shape (n,) or (n, k) [unit of the signal].
    """

    t: NDArray[np.float64]
    values: NDArray[np.float64]


@dataclass(frozen=True)
class JointSeries:
    """Joint angles and rates, as measured (/joint_states) or estimated.

    Attributes
    ----------
    t : NDArray[np.float64]
        Sample times, shape (n,) [s].
    position : NDArray[np.float64]
        θ or θ̂, shape (n, 3) [rad] (θ1 absolute, θ2 and θ3 relative).
    velocity : NDArray[np.float64] | None
        θ̇ or dθ̂/dt, shape (n, 3) [rad/s]; ``None`` when the messages carry no velocity.
    effort : NDArray[np.float64] | None
        τ applied, shape (n, 3) [N m]; ``None`` when absent (and for estimates).
    """

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64] | None
    effort: NDArray[np.float64] | None


@dataclass(frozen=True)
class BeamSeries:
    """The deflection field u(t,r) and its rate ∂u/∂t at the sample points r_k.

    Attributes
    ----------
    t : NDArray[np.float64]
        Sample times, shape (n,) [s].
    r : NDArray[np.float64]
        Abscissae r_k from the clamp, shape (p,) [m].
    u : NDArray[np.float64]
        u(t, r_k) along the beam normal n3, shape (n, p) [m].
    u_dot : NDArray[np.float64]
        ∂u/∂t(t, r_k), shape (n, p) [m/s].
    """

    t: NDArray[np.float64]
    r: NDArray[np.float64]
    u: NDArray[np.float64]
    u_dot: NDArray[np.float64]


@dataclass(frozen=True)
class WrenchSeries:
    """Root loads of the beam at the clamp (the WrenchStamped topics).

    Attributes
    ----------
    t : NDArray[np.float64]
        Sample times, shape (n,) [s].
    moment : NDArray[np.float64]
        Bending moment EI u''(t,0), shape (n,) [N m].
    shear : NDArray[np.float64]
        Shear force EI u'''(t,0), shape (n,) [N].
    """

    t: NDArray[np.float64]
    moment: NDArray[np.float64]
    shear: NDArray[np.float64]


@dataclass(frozen=True)
class RunSeries:
    """Everything a bag of the contract holds about one run.

    Attributes
    ----------
    joint_names : tuple[str, ...]
        The three joints, in model order.
    joints : JointSeries
        Measurement, /joint_states.
    command : TimeSeries | None
        τ command, /effort_controller/commands, values (n, 3) [N m].
    estimate_joints : JointSeries | None
        θ̂, dθ̂/dt, /flexbeam/estimate/joint_states.
    truth_beam, estimate_beam : BeamSeries | None
        u and û at r_k, /flexbeam/{truth,estimate}/beam.
    truth_tip, estimate_tip : TimeSeries | None
        u(t,l) and û(t,l), values (n,) [m], /flexbeam/{truth,estimate}/tip.
    truth_wrench, estimate_wrench : WrenchSeries | None
        Root loads, /flexbeam/{truth,estimate}/root_wrench (truth may be a wrist F/T sensor).
    truth_joints : JointSeries | None
        True θ, θ̇ of the simulator, /flexbeam/truth/joint_states, recorded by ``flexbeam sil``
        when measurement faults make /joint_states differ from the truth.
    target : NDArray[np.float64] | None
        θd of the run (``controller.target_positions`` stored in the bag), shape (3,) [rad];
        ``None`` when the bag does not say.
    """

    joint_names: tuple[str, ...]
    joints: JointSeries
    command: TimeSeries | None = None
    estimate_joints: JointSeries | None = None
    truth_beam: BeamSeries | None = None
    estimate_beam: BeamSeries | None = None
    truth_tip: TimeSeries | None = None
    estimate_tip: TimeSeries | None = None
    truth_wrench: WrenchSeries | None = None
    estimate_wrench: WrenchSeries | None = None
    truth_joints: JointSeries | None = None
    target: NDArray[np.float64] | None = None

    @property
    def duration(self) -> float:
        """Span of the joint-state stamps [s]."""
        t = self.joints.t
        return float(t[-1] - t[0]) if t.size else 0.0

    def until(self, seconds: float) -> RunSeries:
        """Return the part of the run up to ``seconds`` after its first joint sample."""
        return self._between(-np.inf, float(self.joints.t[0]) + seconds)

    def since(self, t: float) -> RunSeries:
        """Return the part of the run from time ``t`` [s] on (every topic)."""
        return self._between(t, np.inf)

    def _between(self, start: float, end: float) -> RunSeries:
        joints = _cut(self.joints, start, end)
        assert joints is not None
        return replace(
            self,
            joints=joints,
            command=_cut(self.command, start, end),
            estimate_joints=_cut(self.estimate_joints, start, end),
            truth_beam=_cut(self.truth_beam, start, end),
            estimate_beam=_cut(self.estimate_beam, start, end),
            truth_tip=_cut(self.truth_tip, start, end),
            estimate_tip=_cut(self.estimate_tip, start, end),
            truth_wrench=_cut(self.truth_wrench, start, end),
            estimate_wrench=_cut(self.estimate_wrench, start, end),
            truth_joints=_cut(self.truth_joints, start, end),
        )

    def applied_torque(self) -> TimeSeries | None:
        """τ for Fig. 8: the applied effort of /joint_states, else the command topic."""
        if self.joints.effort is not None:
            return TimeSeries(self.joints.t, self.joints.effort)
        return self.command


_Part = TypeVar('_Part', TimeSeries, JointSeries, BeamSeries, WrenchSeries)


def _cut(part: _Part | None, start: float, end: float) -> _Part | None:
    # Every array field whose first axis runs over the part's times is cut to [start, end].
    if part is None:
        return None
    keep = (part.t >= start) & (part.t <= end)
    changes = {}
    for f in fields(part):
        value = getattr(part, f.name)
        if isinstance(value, np.ndarray) and value.shape[:1] == part.t.shape and f.name != 'r':
            changes[f.name] = value[keep]
    return replace(part, **changes)


def beam_error(truth: BeamSeries, estimate: BeamSeries) -> NDArray[np.float64]:
    """ũ(t,r_k) = û − u at the truth's stamps, shape (n, p) [m].

    The estimate is interpolated linearly in time onto the truth's stamps (exact when they
    coincide, as in a bag of ``flexbeam sil``). Both must use the same r_k.
    """
    if truth.r.shape != estimate.r.shape or not np.allclose(truth.r, estimate.r):
        msg = (
            f'true and estimated beam use different sample points '
            f'({truth.r.size} and {estimate.r.size} points)'
        )
        raise MessageError(msg)
    if np.array_equal(truth.t, estimate.t):
        # np.interp at its own nodes returns the node values: the same numbers, no copies.
        return np.asarray(estimate.u - truth.u)
    hat = np.column_stack(
        [np.interp(truth.t, estimate.t, estimate.u[:, k]) for k in range(truth.r.size)]
    )
    return np.asarray(hat - truth.u)

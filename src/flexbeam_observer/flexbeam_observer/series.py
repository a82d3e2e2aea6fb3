"""Time series of one run of the arm + beam system, as arrays (no messages, no bag).

A `RunSeries` holds what the contract carries (docs/architecture.md): θ, θ̇, τ applied, the
command, the estimates (θ̂, dθ̂/dt, û(t,r), û(t,l), EI û''(t,0), EI û'''(t,0)) and the beam's
reference values (a simulator or a wrist F/T sensor); all optional but the joint states.
Times [s] from the message stamps.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import MessageError


@dataclass(frozen=True)
class TimeSeries:
    """Samples of a scalar or vector signal: t (n,) [s], values (n,) or (n, k)."""

    t: NDArray[np.float64]
    values: NDArray[np.float64]


@dataclass(frozen=True)
class JointSeries:
    """Joint angles and rates, as measured (/joint_states) or estimated; t (n,) [s].

    ``position`` θ or θ̂ (n, 3) [rad] (θ1 absolute, θ2 and θ3 relative); ``velocity`` θ̇ or
    dθ̂/dt (n, 3) [rad/s], None when the messages carry none; ``effort`` τ applied (n, 3)
    [N m], None when absent (and for estimates).
    """

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64] | None
    effort: NDArray[np.float64] | None


@dataclass(frozen=True)
class BeamSeries:
    """u(t, r_k) along the beam normal n3 [m] and ∂u/∂t [m/s], (n, p), at r_k (p,) [m]."""

    t: NDArray[np.float64]
    r: NDArray[np.float64]
    u: NDArray[np.float64]
    u_dot: NDArray[np.float64]


@dataclass(frozen=True)
class WrenchSeries:
    """Root loads at the clamp: moment EI u''(t,0) [N m] and shear EI u'''(t,0) [N], (n,)."""

    t: NDArray[np.float64]
    moment: NDArray[np.float64]
    shear: NDArray[np.float64]


@dataclass(frozen=True)
class RunSeries:
    """Everything a bag of the contract holds about one run (each field's topic beside it).

    ``truth_joints`` is recorded by ``flexbeam sil`` when measurement faults make
    /joint_states differ from the truth; ``target`` is θd (``controller.target_positions``
    stored in the bag) (3,) [rad], None when the bag does not say.
    """

    joint_names: tuple[str, ...]  # the three joints, in model order
    joints: JointSeries  # /joint_states
    command: TimeSeries | None = None  # /effort_controller/commands, τ (n, 3) [N m]
    estimate_joints: JointSeries | None = None  # /flexbeam/estimate/joint_states
    truth_beam: BeamSeries | None = None  # /flexbeam/truth/beam
    estimate_beam: BeamSeries | None = None  # /flexbeam/estimate/beam
    truth_tip: TimeSeries | None = None  # /flexbeam/truth/tip, u(t,l) (n,) [m]
    estimate_tip: TimeSeries | None = None  # /flexbeam/estimate/tip, û(t,l)
    truth_wrench: WrenchSeries | None = None  # /flexbeam/truth/root_wrench (or a wrist F/T)
    estimate_wrench: WrenchSeries | None = None  # /flexbeam/estimate/root_wrench
    truth_joints: JointSeries | None = None  # /flexbeam/truth/joint_states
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
        # Every series (all fields but joint_names and target) cut to [start, end].
        cut: dict[str, Any] = {f.name: _cut(getattr(self, f.name), start, end)
                               for f in fields(self) if f.name not in ('joint_names', 'target')}
        return replace(self, **cut)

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
        raise MessageError(f'true and estimated beam use different sample points '
                           f'({truth.r.size} and {estimate.r.size} points)')
    if np.array_equal(truth.t, estimate.t):
        # np.interp at its own nodes returns the node values: the same numbers, no copies.
        return np.asarray(estimate.u - truth.u)
    hat = np.column_stack(
        [np.interp(truth.t, estimate.t, estimate.u[:, k]) for k in range(truth.r.size)]
    )
    return np.asarray(hat - truth.u)

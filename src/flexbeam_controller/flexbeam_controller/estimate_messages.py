"""The controller's view of the observer estimate, rebuilt from the estimate messages.

ROS-free support of the controller node. The node gets the estimate only as messages: θ̂, dθ̂/dt
(``/flexbeam/estimate/joint_states``), the root loads EI û''(t,0), EI û'''(t,0)
(``/flexbeam/estimate/root_wrench``) and the field û, ∂û/∂t at the sample points r_k
(``/flexbeam/estimate/beam``), all stamped with the sample time. `estimate_from_messages`
turns them into what `Controller.torque` reads (`flexbeam_controller.controller.BeamEstimate`):
F̂ = F(θ, û''(0), û'''(0)) at the measured θ (A16-A18), as the observer computes it, and the
modal coordinates q̂, q̂̇ by least squares on the design model's mode shapes. The observer's
field is û = Σ φ_j(r/l) q̂_j exactly, so with at least N distinct sample points the fit returns
q̂ to round-off and the node gives the same torque as the embedded runner.

`StampSync` pairs messages of several topics by their stamp, since ROS 2 does not order
messages across topics.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.conversions import BeamField, RootWrench
from flexbeam_msgs_py.errors import MessageError
from flexbeam_sim.model import ArmBeamModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MessageEstimate:
    """The estimate fields the controller uses, at sample time t.

    Attributes
    ----------
    t : float
        Sample time [s].
    q, dq : numpy.ndarray
        Modal coordinates q̂ [m] and rates q̂̇ [m/s] of the design model, shape (N,).
    joint_load : numpy.ndarray
        F̂ = F(θ, û''(0), û'''(0)) [N m] at the measured θ, shape (3,).
    """

    t: float
    q: FloatArray
    dq: FloatArray
    joint_load: FloatArray


def estimate_from_messages(
    model: ArmBeamModel, theta: FloatArray, wrench: RootWrench, field: BeamField
) -> MessageEstimate:
    """Rebuild the controller's estimate from the observer's root wrench and beam field.

    Parameters
    ----------
    model : ArmBeamModel
        The controller's (= observer's) design model.
    theta : numpy.ndarray
        Measured θ [rad] of the same sample, shape (3,).
    wrench : RootWrench
        EI û''(t,0) [N m] (moment) and EI û'''(t,0) [N] (shear).
    field : BeamField
        û, ∂û/∂t [m, m/s] at r_k [m].

    Returns
    -------
    MessageEstimate
        F̂ and q̂, q̂̇ at the field's time.

    Raises
    ------
    MessageError
        Fewer sample points than modes (q̂ would not be determined), or the stamps differ.
    """
    if field.r.size < model.n_modes:
        msg = (f'beam field has {field.r.size} points, fewer than the {model.n_modes} modes '
               'of the design model; raise beam.sample_points')
        raise MessageError(msg)
    if wrench.t != field.t:
        msg = f'root wrench at {wrench.t} s and beam field at {field.t} s are not one sample'
        raise MessageError(msg)
    shapes = model.shape_matrix(field.r)
    coeffs, *_ = np.linalg.lstsq(shapes, np.column_stack((field.u, field.u_dot)), rcond=None)
    load = model.F(theta, wrench.moment / model.EI, wrench.shear / model.EI)
    return MessageEstimate(t=field.t, q=np.array(coeffs[:, 0], dtype=np.float64),
                           dq=np.array(coeffs[:, 1], dtype=np.float64),
                           joint_load=np.asarray(load, dtype=np.float64))


class StampSync:
    """Collect messages of several topics until every topic has one with the same stamp.

    Parameters
    ----------
    topics : tuple of str
        The topics of one set.
    keep : int, optional
        Stamps kept waiting at most; older incomplete sets are dropped (a lost message).
    """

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

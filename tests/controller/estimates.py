"""A stand-in for the observer's estimate: the fields `Controller.torque` reads."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FakeEstimate:
    t: float
    q: np.ndarray
    dq: np.ndarray
    joint_load: np.ndarray

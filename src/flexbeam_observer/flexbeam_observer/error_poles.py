"""Poles of the observer's linearised error system (eqs. 26-30) about the arm at rest.

At rest at θd the error equations are ė = A e, e = x − x̂, with A exactly the Jacobian of the
observer's right-hand side in its own state (`flexbeam_observer.observer.Observer.error_matrix`);
this module summarises its eigenvalues.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: ln(100): an exponential with decay rate σ falls to 1 % after ln(100)/σ.
_LN_100 = math.log(100.0)


@dataclass(frozen=True)
class ErrorPoles:
    """Eigenvalues λ of the error system A [1/s], slowest first, and what they predict.

    σ = −max Re λ [1/s] (negative: the observer diverges, as with eq. 23's printed sign) and the
    time ln(100)/σ [s] to 1 % (``inf`` when σ <= 0).
    """

    poles: NDArray[np.complex128]
    slowest_decay_rate: float
    time_to_1pct: float

    @classmethod
    def from_matrix(cls, error_matrix: FloatArray) -> ErrorPoles:
        """Eigen-decompose the error-system matrix A [1/s]."""
        poles = np.asarray(np.linalg.eigvals(error_matrix), dtype=np.complex128)
        poles = poles[np.lexsort((np.abs(poles.imag), -poles.real))]
        rate = float(-poles[0].real)
        time = _LN_100 / rate if rate > 0.0 else math.inf
        return cls(poles=poles, slowest_decay_rate=rate, time_to_1pct=time)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form: ``poles`` as [re, im] pairs [1/s], the rate [1/s], the time [s]."""
        return {
            'poles': [[float(p.real), float(p.imag)] for p in self.poles],
            'slowest_decay_rate': self.slowest_decay_rate,
            'time_to_1pct': self.time_to_1pct if math.isfinite(self.time_to_1pct) else None,
        }

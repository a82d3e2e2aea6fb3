"""Error metrics of an estimate against a reference time series (docs/evaluation.md, "Metrics").

Each error of the observer (eqs. 22-25: θ̃ = θ̂ − θ, dθ̃/dt, ũ(t,l), EI ũ''(t,0), EI ũ'''(t,0),
‖ũ(t,·)‖) is reduced to a magnitude m(t) (|e| or the norm over joints) and summarised by
`ErrorMetrics`: time-weighted RMS (trapezoidal), max, final, and the times after which m stays
within 5 % / 1 % of its peak (the rate and beam errors start at zero, so the peak, not the
initial error, is the scale).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

SETTLING_FRACTIONS = (0.05, 0.01)
"""Fractions of the peak error for the settling times (5 % and 1 %)."""


@dataclass(frozen=True)
class ErrorMetrics:
    """Summary of one error signal (module docstring), in ``unit``.

    The magnitude at the first sample, its RMS, peak (at ``t_max`` [s]) and last value;
    ``t_5pct``, ``t_1pct`` [s]: to stay within 5 % / 1 % of the peak, None if not reached.
    """

    name: str
    unit: str
    samples: int
    initial: float
    rms: float
    max: float
    t_max: float
    final: float
    t_5pct: float | None
    t_1pct: float | None

    def as_dict(self) -> dict[str, object]:
        """Return the metrics as a JSON-ready dict."""
        return asdict(self)


def magnitude(error: NDArray[np.float64]) -> NDArray[np.float64]:
    """|e(t)| of (n,), or ‖e(t)‖ of (n, k) a column at a time (the numbers of np.linalg.norm)."""
    values = np.asarray(error, dtype=np.float64)
    if values.ndim == 1:
        return np.abs(values)
    columns = values.reshape(values.shape[0], -1)
    total = columns[:, 0] * columns[:, 0]
    for j in range(1, columns.shape[1]):
        total += columns[:, j] * columns[:, j]
    return np.sqrt(total)


def _trapezoid(y: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """∫ y dx by the trapezoidal rule over the last axis of y: scipy's numbers, unimported."""
    values = np.asarray(y, dtype=np.float64)
    steps = np.diff(np.asarray(x, dtype=np.float64))
    areas = steps * (values[..., 1:] + values[..., :-1]) / 2.0
    result: NDArray[np.float64] = areas.sum(axis=-1)
    return result


def settling_time(
    t: NDArray[np.float64], mag: NDArray[np.float64], threshold: float
) -> float | None:
    """Time [s] from ``t[0]`` after which ``mag`` stays ≤ ``threshold`` (0: never above; None)."""
    above = np.flatnonzero(mag > threshold)
    if above.size == 0:
        return 0.0
    last = int(above[-1])
    if last == mag.size - 1:
        return None
    # Linear interpolation of the crossing between sample `last` (above) and `last + 1`.
    m0, m1 = float(mag[last]), float(mag[last + 1])
    t0, t1 = float(t[last]), float(t[last + 1])
    crossing = t0 + (t1 - t0) * (m0 - threshold) / (m0 - m1)
    return crossing - float(t[0])


def error_metrics(
    name: str, unit: str, t: NDArray[np.float64], error: NDArray[np.float64]
) -> ErrorMetrics:
    """Summarise e(t) = estimate − reference, (n,) or (n, k), at increasing t [s], in ``unit``."""
    times = np.asarray(t, dtype=np.float64)
    mag = magnitude(error)
    if times.shape != mag.shape or times.size == 0:
        msg = f'{name}: {times.size} times for {mag.size} error samples'
        raise ValueError(msg)
    span = float(times[-1] - times[0])
    if span > 0.0:
        rms = float(np.sqrt(_trapezoid(mag**2, times) / span))
    else:
        rms = float(np.sqrt(np.mean(mag**2)))
    peak_index = int(np.argmax(mag))
    peak = float(mag[peak_index])
    t_5pct, t_1pct = (settling_time(times, mag, f * peak) for f in SETTLING_FRACTIONS)
    return ErrorMetrics(
        name=name,
        unit=unit,
        samples=int(mag.size),
        initial=float(mag[0]),
        rms=rms,
        max=peak,
        t_max=float(times[peak_index] - times[0]),
        final=float(mag[-1]),
        t_5pct=t_5pct,
        t_1pct=t_1pct,
    )


def beam_rms(r: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return ``sqrt(∫₀ˡ u² dr / l)`` [m] of ``u`` (n, p) sampled at increasing r = 0 … l (p,)."""
    length = float(r[-1] - r[0])
    return np.asarray(np.sqrt(_trapezoid(np.asarray(u) ** 2, r) / length))

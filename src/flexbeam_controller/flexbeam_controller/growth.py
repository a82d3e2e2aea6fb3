"""Detection of sustained growth in a closed loop: the loop losing stability, said once.

Unlike `flexbeam_sim.blowup` (the integrator creating energy), here the simulation is correct
and the closed loop unstable, e.g. the paper scenario's beam modes 5-6 under the sampled PD's
one period of delay. The detector watches the envelope of a non-negative signal s(t) (|u(t, l)|
in `flexbeam sil`), its maximum over windows of ``window_s`` aligned at the first sample, and
reports growth once the envelope has reached ``floor`` and either rose in each of the last
``windows`` windows by at least ``factor`` without slowing down (the last ``windows // 2`` grew,
in log, at least half as much as the first), or rose in two or more consecutive windows by
``fast_factor``. The onset is the start of the window where the rise began; the rate is
ln(envelope / envelope at the onset) / elapsed [1/s] (docs/robustness.md, "Closed-loop growth").
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import itertools
import math

import numpy as np
from numpy.typing import ArrayLike

#: Floor for the tip deflection |u(t, l)| or |û(t, l)| [m], the same for `flexbeam sil` and a
#: node: the 1 mm of the tip settling criterion (issue 4), far above the 10 s paper run's
#: unstable modes (3·10⁻⁵ m) and far below a diverged beam (0.1-0.7 m).
TIP_FLOOR_M = 1e-3
#: Window of the envelope [s].
DEFAULT_WINDOW_S = 1.0
#: Consecutive rising windows that make growth sustained.
DEFAULT_WINDOWS = 5
#: Least growth of the envelope over the rise.
DEFAULT_FACTOR = 2.0
#: Least growth over two or more rising windows that counts whatever the shape of the rise.
DEFAULT_FAST_FACTOR = 5.0
# Slack of the window index: t_k = k/rate is a window edge up to round-off.
_EDGE_SLACK = 1e-9


@dataclass(frozen=True)
class GrowthEvent:
    """Sustained growth: onset, detection [s], rate ln(envelope ratio)/elapsed [1/s], envelope."""

    onset_s: float
    detected_s: float
    rate_per_s: float
    envelope: float

    def message(self, signal: str, unit: str) -> str:
        """Return the one-line report, e.g. for ``signal='|u(t,l)|'``, ``unit='m'``."""
        return (f'sustained growth of {signal} from t = {self.onset_s:.4g} s: its envelope '
                f'grows ×{math.exp(self.rate_per_s):.3g} per second ({self.envelope:.3g} '
                f'{unit} at t = {self.detected_s:.4g} s); the closed loop is unstable')


class GrowthDetector:
    """Watches the envelope of a non-negative signal and reports sustained growth once.

    ``floor`` (the signal's unit), ``window_s`` [s], ``windows``, ``factor``, ``fast_factor``: the
    module docstring. Samples in time order; NaN is ignored, +inf counts as growth; the last,
    incomplete window is not judged.
    """

    def __init__(self, floor: float, window_s: float = DEFAULT_WINDOW_S,
                 windows: int = DEFAULT_WINDOWS, factor: float = DEFAULT_FACTOR,
                 fast_factor: float = DEFAULT_FAST_FACTOR) -> None:
        if not (window_s > 0.0 and windows >= 1 and factor > 1.0 and fast_factor > 1.0
                and floor >= 0.0):
            msg = (f'growth detector: window_s > 0, windows >= 1, factor > 1, fast_factor > 1 '
                   f'and floor >= 0, got {window_s}, {windows}, {factor}, {fast_factor}, {floor}')
            raise ValueError(msg)
        self.floor = float(floor)
        self.window_s = float(window_s)
        self.windows = int(windows)
        self.factor = float(factor)
        self.fast_factor = float(fast_factor)
        self._t0: float | None = None
        self._index = 0                # the open window
        self._envelope = -math.inf     # its running maximum
        self._previous = math.nan      # the last closed window's envelope
        self._rise_start = math.nan    # start time of the rise
        self._rise_envelope = math.nan  # the envelope it rose from
        self._rises = 0
        self._log_ratios: deque[float] = deque(maxlen=self.windows)  # of the last rises
        self._event: GrowthEvent | None = None

    @property
    def event(self) -> GrowthEvent | None:
        """The growth detected so far (None until it is)."""
        return self._event

    def update(self, t: float, value: float) -> GrowthEvent | None:
        """Feed one sample s(t) ≥ 0 at t [s]; return the event at the sample that detects it."""
        index = self._window_of(t)
        event = None
        if index != self._index:
            event = self._close(index)
        if value > self._envelope:  # False for NaN: ignored
            self._envelope = value
        return event

    def update_many(self, t: ArrayLike, values: ArrayLike) -> GrowthEvent | None:
        """Feed K samples (increasing t [s], s(t) ≥ 0) at once: the result of K `update` calls."""
        times = np.asarray(t, dtype=np.float64)
        signal = np.asarray(values, dtype=np.float64)
        if times.size == 0:
            return None
        if self._t0 is None:
            self._t0 = float(times[0])
        index = np.floor((times - self._t0) / self.window_s + _EDGE_SLACK).astype(np.int64)
        # Runs of samples in one window: [starts[j], starts[j + 1]).
        starts = np.concatenate(([0], np.flatnonzero(np.diff(index)) + 1, [index.size]))
        event = None
        for begin, end in itertools.pairwise(starts):
            window = int(index[begin])
            if window != self._index:
                event = self._close(window) or event
            peak = float(np.fmax.reduce(signal[begin:end], initial=-math.inf))
            if peak > self._envelope:
                self._envelope = peak
        return event

    def _slowing(self) -> bool:
        # The rise's last half grew (in log) less than half as much as its first half.
        half = self.windows // 2
        ratios = list(self._log_ratios)
        return sum(ratios[-half:]) < 0.5 * sum(ratios[:half]) if half else False

    def _window_of(self, t: float) -> int:
        if self._t0 is None:
            self._t0 = t
        return math.floor((t - self._t0) / self.window_s + _EDGE_SLACK)

    def _close(self, next_index: int) -> GrowthEvent | None:
        # Judge the open window, then open window ``next_index``.
        t0 = 0.0 if self._t0 is None else self._t0
        envelope, start = self._envelope, t0 + self._index * self.window_s
        self._index, self._envelope = next_index, -math.inf
        if envelope == -math.inf:
            return None  # a window without a (non-NaN) sample
        if envelope > self._previous:
            self._rises += 1
            self._log_ratios.append(math.log(envelope / self._previous)
                                    if self._previous > 0.0 else math.inf)
        else:
            # First window, or not higher than the last: a rise may start here.
            self._rise_start, self._rise_envelope, self._rises = start, envelope, 0
            self._log_ratios.clear()
        self._previous = envelope
        if self._event is not None or envelope < self.floor:
            return None
        exponential = (self._rises >= self.windows
                       and envelope >= self.factor * self._rise_envelope
                       and not self._slowing())
        fast = self._rises >= 2 and envelope >= self.fast_factor * self._rise_envelope
        if not (exponential or fast):
            return None
        elapsed = start - self._rise_start
        rate = (math.log(envelope / self._rise_envelope) if self._rise_envelope > 0.0
                else math.inf) / elapsed
        self._event = GrowthEvent(onset_s=self._rise_start, detected_s=start + self.window_s,
                                  rate_per_s=rate, envelope=envelope)
        return self._event

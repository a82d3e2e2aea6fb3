"""Terminal progress bar of long runs (`flexbeam sil`, `flexbeam eval`), drawn on a TTY only."""

from __future__ import annotations

import sys
import time
from typing import TextIO

_BAR_WIDTH = 30
# Redraw at most this often [s]: drawing every control period would cost more than the
# simulation step itself at 1 kHz.
_REDRAW_PERIOD_S = 0.2


class ProgressBar:
    """Progress of ``total_s`` simulated seconds on a line of ``stream``, drawn if it is a TTY."""

    def __init__(self, total_s: float, stream: TextIO | None = None, enabled: bool = True) -> None:
        self._total_s = max(float(total_s), 1e-12)
        self._stream = sys.stderr if stream is None else stream
        isatty = getattr(self._stream, 'isatty', None)
        self._active = bool(enabled and isatty is not None and isatty())
        self._start = time.monotonic()
        self._last_draw = -float('inf')
        self._t_s = 0.0

    @property
    def active(self) -> bool:
        """Whether the bar is drawn (enabled and the stream is a terminal)."""
        return self._active

    def update(self, t_s: float) -> None:
        """Redraw the bar for simulated time ``t_s`` [s] if enough wall time has passed."""
        self._t_s = t_s
        if not self._active:
            return
        now = time.monotonic()
        if now - self._last_draw < _REDRAW_PERIOD_S:
            return
        self._last_draw = now
        self._draw(t_s, now)

    def close(self, t_s: float | None = None) -> None:
        """Draw the final state at ``t_s`` [s] (default: the last `update`) and end the line."""
        if not self._active:
            return
        self._draw(self._t_s if t_s is None else t_s, time.monotonic())
        self._stream.write('\n')
        self._stream.flush()
        self._active = False

    def _draw(self, t_s: float, now: float) -> None:
        fraction = min(max(t_s / self._total_s, 0.0), 1.0)
        filled = round(fraction * _BAR_WIDTH)
        wall = now - self._start
        rtf = t_s / wall if wall > 0.0 else 0.0
        bar = '#' * filled + '-' * (_BAR_WIDTH - filled)
        line = f'\r[{bar}] {100.0 * fraction:5.1f} %  t = {t_s:7.3f} s  RTF {rtf:6.2f}'
        self._stream.write(line)
        self._stream.flush()

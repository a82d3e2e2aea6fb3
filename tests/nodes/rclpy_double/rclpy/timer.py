"""Test double of ``rclpy.timer``."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.clock import Clock


class Timer:
    """Periodic timer on a clock; ready when the clock has reached the next call time."""

    def __init__(self, callback: Callable[[], None], timer_period_ns: int, clock: Clock) -> None:
        self.callback = callback
        self.timer_period_ns = timer_period_ns
        self._clock = clock
        self._canceled = False
        self._next_call_ns = clock.now().nanoseconds + timer_period_ns

    @property
    def clock(self) -> Clock:
        """The clock the timer runs on."""
        return self._clock

    def is_ready(self) -> bool:
        """Whether the timer is due."""
        return not self._canceled and self._clock.now().nanoseconds >= self._next_call_ns

    def is_canceled(self) -> bool:
        """Whether the timer was cancelled."""
        return self._canceled

    def cancel(self) -> None:
        """Stop the timer."""
        self._canceled = True

    def _fire(self) -> None:
        """Call the callback and schedule the next call (missed periods are skipped)."""
        now = self._clock.now().nanoseconds
        self._next_call_ns += self.timer_period_ns
        if self._next_call_ns <= now:
            missed = (now - self._next_call_ns) // self.timer_period_ns + 1
            self._next_call_ns += missed * self.timer_period_ns
        self.callback()

"""Timing decisions of the flexbeam nodes, without ROS: plant pacing and the controller watchdog.

The plant node publishes ``/clock``, so it cannot run on ROS time itself; it paces its steps
from steady (monotonic wall) time. `Pacer` says how many plant periods are due at a steady
time; the node steps that many inside one timer callback, because rclpy timers at the plant
rate (1 kHz) stall the executor (ros2/rclpy#1223). `Watchdog` tells the controller node when
its newest estimate is too old to act on.
"""

import math

#: Steady time the lockstep plant waits for a command before it steps anyway [s].
LOCKSTEP_TIMEOUT = 1.0

#: Period of the plant node's steady-clock timer [s]: 200 Hz, below the ~500 Hz at which rclpy
#: timers start to stall (ros2/rclpy#1223), so at 1 kHz each callback steps about 5 periods.
TICK_PERIOD = 0.005

#: Periods stepped at most in one timer callback; a plant further behind drops the backlog
#: (counted in `Pacer.overruns`) instead of bursting, so that it cannot fall behind for ever.
MAX_BURST = 100


class Pacer:
    """How many plant periods are due, paced by the real-time factor or in lockstep.

    Parameters
    ----------
    period : float
        Plant period 1/sim.rate_hz [s].
    real_time_factor : float
        Simulated time per steady time (``sim.real_time_factor``). 0 = lockstep: one period
        after each command that answers the last published state, or after
        ``lockstep_timeout`` without one.
    lockstep_timeout : float, optional
        Steady time to wait for the command in lockstep [s].
    max_burst : int, optional
        Most periods due at once; beyond it the backlog is dropped and counted.

    Notes
    -----
    Paced mode keeps the simulated time t_k = k·period on the line
    t = t_0 + factor·(s − s_0) of steady time s, re-anchored whenever the factor changes or
    the backlog exceeds ``max_burst`` (so a stalled machine resumes in real time instead of
    racing to catch up).
    """

    def __init__(
        self,
        period: float,
        real_time_factor: float,
        lockstep_timeout: float = LOCKSTEP_TIMEOUT,
        max_burst: int = MAX_BURST,
    ) -> None:
        if not period > 0.0:
            msg = f'period must be > 0, got {period}'
            raise ValueError(msg)
        self._period = period
        self._timeout = lockstep_timeout
        self._max_burst = max_burst
        self._factor = 0.0
        self._anchor: tuple[float, int] | None = None
        self._steps = 0
        self._published_at: float | None = None
        self._answered = True
        self.overruns = 0
        """Periods dropped because the plant fell more than ``max_burst`` behind."""
        self.timeouts = 0
        """Lockstep periods stepped without a command (the command did not come in time)."""
        self.set_real_time_factor(real_time_factor)

    @property
    def lockstep(self) -> bool:
        """True when the plant waits for the command after each publish."""
        return self._factor == 0.0

    def set_real_time_factor(self, real_time_factor: float) -> None:
        """Change the pacing (run-time parameter ``sim.real_time_factor``)."""
        if not (math.isfinite(real_time_factor) and real_time_factor >= 0.0):
            msg = f'real_time_factor must be finite and >= 0, got {real_time_factor}'
            raise ValueError(msg)
        self._factor = real_time_factor
        self._anchor = None

    def due(self, now: float) -> int:
        """Return the number of periods to step at steady time ``now`` [s]."""
        if self.lockstep:
            if self._answered:
                return 1
            if self._published_at is not None and now - self._published_at >= self._timeout:
                self.timeouts += 1
                return 1
            return 0
        if self._anchor is None:
            self._anchor = (now, self._steps)
            return 1
        start, start_steps = self._anchor
        # A millionth of a period absorbs the round-off of summed clock readings.
        elapsed = (now - start) * self._factor / self._period
        target = start_steps + math.floor(elapsed + 1e-6) + 1
        count = target - self._steps
        if count > self._max_burst:
            self.overruns += count - self._max_burst
            self._anchor = (now, self._steps + self._max_burst - 1)
            count = self._max_burst
        return max(count, 0)

    def published(self, now: float, count: int = 1) -> None:
        """Record that ``count`` periods were stepped and their states published at ``now``."""
        self._steps += count
        self._published_at = now
        self._answered = False

    def command_received(self) -> None:
        """Record that a command answering the last published state arrived."""
        self._answered = True


class Watchdog:
    """Whether the newest input is older than a timeout.

    Parameters
    ----------
    timeout : float
        Maximum age of the newest input (``controller.timeout``) [s].
    """

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self._last: float | None = None
        self.expiries = 0
        """Times the watchdog went from fresh to expired."""
        self._was_expired = True

    @property
    def stale(self) -> bool:
        """Whether the last `expired` or `expire` left the watchdog expired."""
        return self._was_expired and self._last is not None

    def feed(self, now: float) -> None:
        """Record an input of time ``now`` [s] (never moves the newest input back)."""
        self._last = now if self._last is None else max(self._last, now)
        self._was_expired = False

    def expire(self) -> None:
        """Declare the input stale now (a steady-clock timeout without any input)."""
        if not self._was_expired:
            self.expiries += 1
        self._was_expired = True

    def expired(self, now: float) -> bool:
        """Tell whether nothing arrived yet or the newest input is older than the timeout."""
        # 1 ns of slack: stamps are float seconds, and 1.05 - 1.0 > 0.05 in binary.
        stale = self._last is None or now - self._last > self.timeout + 1e-9
        if stale and not self._was_expired:
            self.expiries += 1
        self._was_expired = stale
        return stale

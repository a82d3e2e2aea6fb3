"""Timing decisions of the flexbeam nodes, without ROS: plant pacing and the controller watchdog.

`Pacer` says how many plant periods the plant node (which publishes ``/clock`` and so paces from
steady time) may step: those due by the real-time factor, while at most L = ``sim.command_lag``
states wait for their answer (1 in lockstep). The controller answers each state once, in order,
so states sent minus commands received are the states waiting. `Watchdog` tells the controller
node when its newest estimate is too old. docs/ros2.md, "Timing", gives the rules and reasons.
"""

import math

#: Steady time the plant waits for a command before it steps on the one it holds [s].
LOCKSTEP_TIMEOUT = 1.0

#: Steady time after which the controller node answers with G(θ) when no command could be sent
#: (no sample, or its estimate did not come) [s]. Not ``controller.timeout``: a loaded machine
#: can stall a simulated loop that long, and its answer must not depend on the machine.
SILENCE_TIMEOUT = 1.0

#: Period of the plant node's steady-clock timer [s]: 200 Hz, below the ~500 Hz at which rclpy
#: timers start to stall (ros2/rclpy#1223); the command callback steps the periods in between.
TICK_PERIOD = 0.005

#: Period of that timer in lockstep [s], where the command callback steps: it only catches the
#: start gate and a missing answer (`LOCKSTEP_TIMEOUT`).
LOCKSTEP_TICK = 0.05

#: Simulated time the paced plant may fall behind its real-time line and still catch up [s];
#: further behind, the line is moved (the time is lost, counted in `Pacer.lost`).
MAX_BACKLOG = 0.1


class Pacer:
    """How many plant periods may be stepped: due by the real-time factor, at most L unanswered.

    ``period`` T [s]; ``real_time_factor`` 0 = lockstep (the embedded runner's timing);
    ``command_lag`` L (paced only); ``lockstep_timeout`` [s] before stepping on the command held;
    ``max_backlog`` [s] behind the real-time line t = t_0 + factor·(s − s_0) that is caught up.
    """

    def __init__(
        self,
        period: float,
        real_time_factor: float,
        command_lag: int = 1,
        lockstep_timeout: float = LOCKSTEP_TIMEOUT,
        max_backlog: float = MAX_BACKLOG,
    ) -> None:
        self._period = period
        self._paced_lag = int(command_lag)
        self._timeout = lockstep_timeout
        self._max_backlog = max(1, round(max_backlog / period))
        self._factor = 0.0
        self._anchor: tuple[float, int] | None = None
        self._closed = False
        self._waiting_since: float | None = None
        self._waited_for = -1
        # Periods stepped (= states published), states sent since the loop closed that no
        # command answered yet, commands received, paced periods that waited for an answer,
        # periods lost to a stall (the line moved), periods stepped without their answer.
        self.steps = self.unanswered = self.commands = self.waits = self.lost = 0
        self.timeouts = 0
        self.set_real_time_factor(real_time_factor)

    @property
    def lockstep(self) -> bool:
        """True when the plant steps as fast as the answers come."""
        return self._factor == 0.0

    @property
    def real_time_factor(self) -> float:
        """The factor asked for (0 = lockstep)."""
        return self._factor

    @property
    def lag(self) -> int:
        """Command lag L [periods]: states that may wait for their answer."""
        return 1 if self.lockstep else self._paced_lag

    def set_real_time_factor(self, real_time_factor: float) -> None:
        """Change the pacing (run-time parameter ``sim.real_time_factor``)."""
        if not (math.isfinite(real_time_factor) and real_time_factor >= 0.0):
            msg = f'real_time_factor must be finite and >= 0, got {real_time_factor}'
            raise ValueError(msg)
        self._factor = real_time_factor
        self._anchor = None
        self.unanswered = min(self.unanswered, self.lag)

    def due(self, now: float) -> int:
        """Return the number of periods to step at steady time ``now`` [s]."""
        wanted = self._wall_due(now)
        if wanted <= 0:
            return 0
        if not self._closed and not self.lockstep:
            return wanted  # open loop: no controller has answered yet
        count = min(wanted, self.lag - self.unanswered)
        if count > 0:
            self._waiting_since = None
            return count
        if self._waited_for != self.steps and not self.lockstep:
            self._waited_for = self.steps
            self.waits += 1
        if self._waiting_since is None:
            self._waiting_since = now
        elif now - self._waiting_since >= self._timeout:
            # Nothing for so long (a lost message, a dead controller): step on what is held.
            self._waiting_since = None
            self.timeouts += 1
            self.unanswered = self.lag - 1
            return 1
        return 0

    def _wall_due(self, now: float) -> int:
        if self.lockstep:
            return 1
        if self._anchor is None:
            self._anchor = (now, self.steps)
            return 1
        start, start_steps = self._anchor
        # A millionth of a period absorbs the round-off of summed clock readings.
        elapsed = (now - start) * self._factor / self._period
        count = start_steps + math.floor(elapsed + 1e-6) + 1 - self.steps
        if count > self._max_backlog:
            self.lost += count - 1
            self._anchor = (now, self.steps)
            return 1
        return count

    def published(self, sent: bool = True) -> None:
        """Record that a period was stepped; ``sent``: its state went out (not a dropout)."""
        self.steps += 1
        if sent and (self._closed or self.lockstep):
            self.unanswered += 1

    def close_loop(self) -> None:
        """Count every state from the next one on as waiting for its answer (a controller is up).

        Else the first command answers the newest state, and one for an older puts the plant ahead.
        """
        self._closed = True

    def command_received(self) -> None:
        """Record a command: it answers the oldest state waiting, if any."""
        self.commands += 1
        if not self._closed:
            # The loop closes: this answers the newest state; any older one the controller
            # still answers finds none waiting.
            self._closed = True
            self.unanswered = 0
        self.unanswered = max(0, self.unanswered - 1)


class PaceReport:
    """Once a second of steady time, the real-time factor achieved while the plant falls behind."""

    def __init__(self, pacer: Pacer, period: float, start: float) -> None:
        self._pacer = pacer
        self._period = period
        self._start = (start, 0)
        self._last = (start, 0, 0)

    def restart(self, now: float) -> None:
        """Count the run from ``now`` [s] (when the loop closes: the first command)."""
        self._start = (now, self._pacer.steps)
        self._last = (now, self._pacer.steps, self._pacer.waits)

    def line(self, now: float) -> str | None:
        """Return the report due at ``now`` [s]: None unless a second passed and it fell behind."""
        since, steps, waits = self._last
        if now - since < 1.0:
            return None
        pacer = self._pacer
        self._last = (now, pacer.steps, pacer.waits)
        if pacer.lockstep or (pacer.waits == waits and pacer.lost == 0):
            return None
        factor = (pacer.steps - steps) * self._period / (now - since)
        return (f'behind real time: {factor:.3f}x achieved of {pacer.real_time_factor}x '
                f'wanted in the last {now - since:.1f} s; {pacer.waits - waits} periods waited '
                f'for their command (lag {pacer.lag} periods)')

    def summary(self, now: float) -> str:
        """Return the whole run: periods, simulated per wall time, waits, stalls, timeouts."""
        pacer = self._pacer
        since, steps0 = self._start
        wall = max(now - since, 1e-9)
        steps = pacer.steps - steps0
        simulated = steps * self._period
        mode = ('lockstep' if pacer.lockstep
                else f'paced at {pacer.real_time_factor}x, lag {pacer.lag} periods')
        return (f'{steps} periods ({simulated:.3f} s simulated) in {wall:.3f} s wall since the '
                f'loop closed ({pacer.steps} in all), {mode}: {simulated / wall:.3f}x real time, '
                f'{steps / wall:.0f} periods/s; {pacer.waits} periods waited, {pacer.lost} lost '
                f'to stalls, {pacer.timeouts} without their command')


class Watchdog:
    """Whether the newest input is older than ``timeout`` [s] (``controller.timeout``)."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self._last: float | None = None
        self.expiries = 0  # times it went from fresh to expired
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

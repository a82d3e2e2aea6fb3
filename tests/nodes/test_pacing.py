"""Plant pacing from steady time and the controller watchdog (no ROS needed)."""

import pytest

from flexbeam_msgs_py.node.pacing import Pacer, PaceReport, Watchdog

PERIOD = 1e-3


def _run(pacer: Pacer, wall: float, tick: float, delay: float = 0.0) -> list[int]:
    """Age of the newest answer [periods] at each period, a timer ticking every ``tick`` s.

    A controller answers every state, in order, ``delay`` s of steady time after it went out
    (state 0 at once: the loop is closed from the start).
    """
    ages: list[int] = []
    sent_at: list[float] = []
    answered = 0
    now = 0.0
    while now <= wall + 1e-12:
        while True:
            count = pacer.due(now)
            for _ in range(count):
                ages.append(pacer.steps - answered + 1 if answered else 0)
                pacer.published()
                sent_at.append(now)
            if answered < pacer.steps and (not answered or sent_at[answered] + delay <= now):
                pacer.command_received()
                answered += 1
            elif not count:
                break
        now += tick
    return ages


@pytest.mark.parametrize('factor', [0.5, 1.0, 2.0, 3.7])
def test_paced_plant_keeps_simulated_time_at_factor_times_wall_time(factor: float) -> None:
    # After wall time s the plant has stepped floor(factor s / h) + 1 periods (the first one at
    # s = 0), whatever the tick; so simulated time tracks factor * wall time to one period.
    for tick in (0.005, 0.0123):
        pacer = Pacer(PERIOD, factor, command_lag=3)
        wall = 0.5
        steps = len(_run(pacer, wall, tick))
        last_tick = tick * int(wall / tick + 1e-9)
        assert steps == int(factor * last_tick / PERIOD + 1e-9) + 1
        assert pacer.waits == pacer.lost == pacer.timeouts == 0


def test_a_late_answer_makes_the_plant_wait_never_step_on_an_old_command() -> None:
    # Answers that take 5 ms with a lag of 3: the plant never holds an answer older than 3
    # periods; it waits, so simulated time falls behind wall time (3 periods per 5 ms), counted.
    pacer = Pacer(PERIOD, 1.0, command_lag=3)
    ages = _run(pacer, 0.2, 0.0005, delay=0.005)
    assert max(ages) == 3
    assert 0.55 * 0.2 / PERIOD < len(ages) < 0.65 * 0.2 / PERIOD
    assert pacer.waits > 0
    assert pacer.timeouts == 0


def test_a_stalled_plant_moves_its_line_instead_of_racing() -> None:
    pacer = Pacer(PERIOD, 1.0, command_lag=3, max_backlog=0.1)
    assert pacer.due(0.0) == 1
    pacer.published()
    pacer.command_received()
    # A 2 s stall: 2000 periods due; the backlog beyond 0.1 s is lost, not raced through.
    assert pacer.due(2.0) == 1
    assert pacer.lost == 1999
    pacer.published()
    assert pacer.due(2.01) == 2  # 10 due, 2 more before an answer is 3 periods old


def test_before_the_first_command_the_paced_plant_runs_open_loop() -> None:
    pacer = Pacer(PERIOD, 1.0, command_lag=3)
    for k in range(101):  # no controller: real time
        assert pacer.due(k * PERIOD) == 1
        pacer.published()
    assert pacer.waits == 0
    pacer.command_received()  # the loop closes: from now on at most 3 states wait
    assert pacer.due(0.2) == 3


def test_changing_the_factor_reanchors() -> None:
    pacer = Pacer(PERIOD, 1.0, command_lag=3)
    assert len(_run(pacer, 0.1, 0.01)) == 101
    pacer.set_real_time_factor(2.0)
    assert pacer.due(0.2) == 1  # re-anchored: no jump of 200 periods
    with pytest.raises(ValueError, match='finite and >= 0'):
        pacer.set_real_time_factor(-1.0)


def test_lockstep_steps_once_per_answer_and_times_out() -> None:
    pacer = Pacer(PERIOD, 0.0, command_lag=3, lockstep_timeout=1.0)
    assert pacer.lockstep
    assert pacer.lag == 1  # lockstep is the embedded runner's timing, whatever the lag
    assert pacer.due(0.0) == 1  # the first state goes out at once
    pacer.published()
    assert pacer.due(0.5) == 0  # waiting for the controller
    pacer.command_received()
    assert pacer.due(0.5) == 1
    pacer.published()
    assert pacer.due(0.6) == 0
    assert pacer.due(1.59) == 0
    assert pacer.due(1.6) == 1  # no answer for 1 s: step on the held command, counted
    assert pacer.timeouts == 1
    pacer.published()
    assert pacer.due(1.7) == 0
    pacer.command_received()  # (a command has no stamp: a late answer counts for the next)
    assert pacer.due(1.7) == 1
    assert pacer.waits == 0  # in lockstep waiting is the mode, not a fall behind


def test_a_state_not_sent_waits_for_no_answer() -> None:
    pacer = Pacer(PERIOD, 0.0)
    pacer.due(0.0)
    pacer.published(sent=False)  # a sensor dropout: no command will answer it
    assert pacer.due(0.0) == 1


def test_the_report_says_when_the_plant_falls_behind() -> None:
    pacer = Pacer(PERIOD, 1.0, command_lag=3)
    report = PaceReport(pacer, PERIOD, 0.0)
    _run(pacer, 0.999, 0.001)
    assert report.line(0.5) is None  # not a second yet
    assert report.line(1.0) is None  # on time: nothing to say
    slow = Pacer(PERIOD, 1.0, command_lag=3)
    report = PaceReport(slow, PERIOD, 0.0)
    _run(slow, 1.0, 0.0005, delay=0.005)
    line = report.line(1.0)
    assert line is not None
    assert 'behind real time' in line
    assert 'lag 3' in line
    assert 'periods/s' in report.summary(1.0)


def test_watchdog_expires_after_the_timeout() -> None:
    dog = Watchdog(0.05)
    assert dog.expired(0.0)  # nothing yet
    dog.feed(1.0)
    assert not dog.expired(1.05)
    assert dog.expired(1.0501)
    assert dog.expired(2.0)
    assert dog.expiries == 1  # counted once per fresh -> stale transition
    dog.feed(2.0)
    assert not dog.expired(2.01)
    assert dog.expired(3.0)
    assert dog.expiries == 2


def test_watchdog_expire_and_late_inputs() -> None:
    dog = Watchdog(0.05)
    dog.feed(1.0)
    dog.feed(0.5)  # a late input never moves the newest one back
    assert not dog.expired(1.04)
    dog.expire()  # the steady-clock timer: nothing came
    assert dog.stale
    assert dog.expiries == 1
    dog.feed(1.1)
    assert not dog.stale


def test_a_loop_closed_from_the_start_counts_every_state() -> None:
    # A controller is up: states 0.. wait for their answers from the first one on, so the
    # first command answers state 0 and the plant is never more than L states ahead.
    pacer = Pacer(PERIOD, 1.0, command_lag=3)
    pacer.close_loop()
    for k in range(3):
        assert pacer.due(k * PERIOD) == 1
        pacer.published()
    assert pacer.due(0.1) == 0  # the fourth state waits for the answer to the first
    pacer.command_received()
    assert pacer.due(0.1) == 1

"""Plant pacing from steady time and the controller watchdog (no ROS needed)."""

import pytest

from flexbeam_msgs_py.pacing import Pacer, Watchdog

PERIOD = 1e-3


def _run(pacer: Pacer, wall: float, tick: float) -> int:
    """Steps done when the node's timer ticks every ``tick`` seconds for ``wall`` seconds."""
    steps = 0
    now = 0.0
    while now <= wall + 1e-12:
        count = pacer.due(now)
        steps += count
        if count:
            pacer.published(now, count)
        now += tick
    return steps


@pytest.mark.parametrize('factor', [0.5, 1.0, 2.0, 3.7])
def test_paced_plant_keeps_simulated_time_at_factor_times_wall_time(factor: float) -> None:
    # After wall time s the plant has stepped floor(factor s / h) + 1 periods (the first one at
    # s = 0), whatever the tick; so simulated time tracks factor * wall time to one period.
    for tick in (0.005, 0.0123):
        pacer = Pacer(PERIOD, factor)
        wall = 0.5
        steps = _run(pacer, wall, tick)
        last_tick = tick * int(wall / tick + 1e-9)
        assert steps == int(factor * last_tick / PERIOD + 1e-9) + 1
        assert pacer.overruns == 0


def test_a_stalled_plant_drops_the_backlog_instead_of_racing() -> None:
    pacer = Pacer(PERIOD, 1.0, max_burst=100)
    assert pacer.due(0.0) == 1
    pacer.published(0.0)
    # A 2 s stall: 2000 periods due, only 100 stepped, the rest counted as overrun.
    assert pacer.due(2.0) == 100
    pacer.published(2.0, 100)
    assert pacer.overruns == 2000 - 100
    # Then real time again from the new anchor.
    assert pacer.due(2.01) == 10


def test_changing_the_factor_reanchors() -> None:
    pacer = Pacer(PERIOD, 1.0)
    assert _run(pacer, 0.1, 0.01) == 101
    pacer.set_real_time_factor(2.0)
    assert pacer.due(0.2) == 1  # re-anchored: no jump of 200 periods
    pacer.published(0.2)
    assert pacer.due(0.21) == 20
    with pytest.raises(ValueError, match='finite and >= 0'):
        pacer.set_real_time_factor(-1.0)


def test_lockstep_waits_for_the_command_then_times_out() -> None:
    pacer = Pacer(PERIOD, 0.0, lockstep_timeout=1.0)
    assert pacer.lockstep
    assert pacer.due(0.0) == 1  # the first state goes out at once
    pacer.published(0.0)
    assert pacer.due(0.5) == 0  # waiting for the controller
    pacer.command_received()
    assert pacer.due(0.5) == 1
    pacer.published(0.5)
    assert pacer.due(1.49) == 0
    assert pacer.due(1.5) == 1  # no command for 1 s: step anyway, counted
    assert pacer.timeouts == 1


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

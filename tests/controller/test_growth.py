"""The sustained-growth detector on synthetic envelopes: growing, decaying, transient, noise."""

import math

import numpy as np
import pytest

from flexbeam_controller.growth import GrowthDetector, GrowthEvent

RATE_HZ = 1000.0
FLOOR = 1e-3


def _signal(duration: float, amplitude) -> tuple[np.ndarray, np.ndarray]:
    # |a(t) sin(2π 200 t)|: a 200 Hz mode (as the paper scenario's beam mode 5), envelope a(t).
    t = np.arange(round(duration * RATE_HZ) + 1) / RATE_HZ
    return t, np.abs(amplitude(t) * np.sin(2 * np.pi * 200.0 * t + 0.3))


def _paper_like(t: np.ndarray) -> np.ndarray:
    # The default 30 s run's tip: a 4.4 mm transient decaying at 1.8 1/s, and a mode growing
    # at 0.31 1/s from 1e-5 m at 5 s (measured: ×1.36 per second from 5 s, 1.1 mm at 20 s).
    return 4.4e-3 * np.exp(-1.8 * t) + 1e-5 * np.exp(0.31 * (t - 5.0))


def _run(t: np.ndarray, s: np.ndarray, **kwargs) -> tuple[GrowthDetector, list[GrowthEvent]]:
    detector = GrowthDetector(FLOOR, **kwargs)
    updates = (detector.update(float(tk), float(sk)) for tk, sk in zip(t, s, strict=True))
    events = [e for e in updates if e is not None]
    return detector, events


def test_growth_is_reported_once_with_its_onset_and_rate() -> None:
    t, s = _signal(30.0, _paper_like)
    detector, events = _run(t, s)
    assert len(events) == 1
    event = events[0]
    assert event is detector.event
    # The rise starts at the window holding the envelope's minimum (at 4.45 s, where the
    # decaying transient meets the growing mode).
    amplitude = _paper_like(t)
    assert event.onset_s == math.floor(t[np.argmin(amplitude)]) == 4.0
    # Detected at the end of the first window in which the growing mode reaches the floor.
    late = t >= 5.0
    crossing = t[late][np.argmax(amplitude[late] >= FLOOR)]
    assert crossing < event.detected_s <= math.floor(crossing) + 1.0
    assert event.envelope >= FLOOR
    assert event.rate_per_s == pytest.approx(0.31, rel=0.1)
    assert 'from t = 4 s' in event.message('|u(t,l)|', 'm')


def test_the_same_signal_ten_seconds_long_is_not_reported() -> None:
    # The paper's 10 s run: the transient decays, the growing mode stays far below the floor.
    t, s = _signal(10.0, _paper_like)
    assert _run(t, s)[0].event is None


@pytest.mark.parametrize('amplitude', [
    lambda t: 5e-3 * np.exp(-0.2 * t),                       # a slowly decaying mode
    lambda t: 5e-3 + 0 * t,                                  # a steady oscillation
    lambda t: 5e-3 * np.exp(-1.0 * t) * (1 + 0.9 * np.sin(3.0 * t)),  # beating transient
    lambda t: 2e-3 * (1 - np.exp(-0.5 * t)),                 # rise to a new steady level
], ids=['decaying', 'steady', 'beating', 'settling-rise'])
def test_bounded_signals_are_not_reported(amplitude) -> None:
    t, s = _signal(40.0, amplitude)
    assert _run(t, s)[0].event is None


def test_stationary_noise_above_the_floor_is_not_reported() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(40001) / RATE_HZ
    assert _run(t, np.abs(rng.normal(0.0, 5e-3, t.size)))[0].event is None


def test_growth_below_the_floor_is_not_reported_until_it_reaches_it() -> None:
    t, s = _signal(30.0, lambda t: 1e-8 * np.exp(0.3 * t))  # 81 µm at 30 s
    assert _run(t, s)[0].event is None
    event = GrowthDetector(1e-5).update_many(t, s)
    assert event is not None
    # 1e-5 is reached at ln(1e3)/0.3 = 23.0 s: confirmed at the end of that window.
    assert event.detected_s == 24.0
    assert event.onset_s == 0.0


def test_a_slow_growth_is_reported_once_it_has_doubled() -> None:
    t, s = _signal(40.0, lambda t: 2e-3 * np.exp(0.05 * t))
    event = _run(t, s)[0].event
    assert event is not None
    assert event.onset_s == pytest.approx(0.0)
    # ×2 needs ln 2 / 0.05 = 13.9 s: the 15th window confirms it.
    assert event.detected_s == pytest.approx(15.0)


def test_a_loop_that_diverges_into_saturation_within_seconds_is_reported() -> None:
    # The envelope of realistic.yaml with an undamped beam (three periods of loop
    # delay: a mode near 770 rad/s grows at +1.53 1/s, then the torques saturate), per 1 s
    # window [mm]: it rises only four windows in a row, and slows down.
    windows = [3.6, 13.6, 24.9, 29.6, 31.8, 29.1, 28.4]
    t, s = _signal(6.999, lambda t: 1e-3 * np.take(windows, np.floor(t).astype(int)))
    event = _run(t, s)[0].event
    assert event is not None
    assert (event.onset_s, event.detected_s) == (0.0, 3.0)


def test_update_many_equals_update() -> None:
    t, s = _signal(30.0, _paper_like)
    s[1234] = np.nan  # ignored by both
    reference = _run(t, s)[0].event
    detector = GrowthDetector(FLOOR)
    events = [detector.update_many(t[k:k + 700], s[k:k + 700]) for k in range(0, t.size, 700)]
    assert [e for e in events if e is not None] == [reference]


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match='factor > 1'):
        GrowthDetector(FLOOR, factor=1.0)

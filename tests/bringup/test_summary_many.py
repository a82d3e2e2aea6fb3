"""SummaryTracker.observe_many gives the summary of the per-period observe calls."""

import itertools

import numpy as np
import pytest

from flexbeam_bringup.summary import SummaryTracker


def _series(count: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    t = np.arange(count) * 0.05
    theta = rng.normal(size=(count, 3))
    theta_hat = theta + rng.normal(scale=1e-2, size=(count, 3))
    # Tips around the 1 mm threshold, so that the settling time moves; a NaN shear is skipped.
    tip = rng.normal(scale=1.5e-3, size=count)
    shear = rng.normal(size=count)
    shear[count // 3] = np.nan
    return t, theta, theta_hat, tip, shear


@pytest.mark.parametrize('split', [[1], [1, 7], [40], [3, 17, 30, 79]])
def test_observe_many_equals_observe(split: list[int]) -> None:
    # 100 samples over 4.95 s (the 4 s check inside), a step between two samples, fed once
    # sample by sample (observe, count_step) and once in blocks cut at ``split``.
    t, theta, theta_hat, tip, shear = _series(100, len(split))
    theta_d = np.array([0.1, 0.2, 0.3])
    one, many = SummaryTracker(theta_d), SummaryTracker(theta_d)
    for k in range(t.size):
        if k:
            one.count_step()
        one.observe(float(t[k]), theta[k], theta_hat[k], float(tip[k]), float(shear[k]))
    many.observe_many(t[:1], theta[:1], theta_hat[:1], tip[:1], shear[:1])
    bounds = [1, *split, t.size]
    for start, stop in itertools.pairwise(bounds):
        many.observe_many(t[start:stop], theta[start:stop], theta_hat[start:stop],
                          tip[start:stop], shear[start:stop], stepped=True)
    assert many.finish(2, 1.0, False) == one.finish(2, 1.0, False)


def test_settling_and_period_from_blocks() -> None:
    tracker = SummaryTracker(np.zeros(3))
    t: np.ndarray = np.arange(5) * 1e-3
    tip = np.array([2e-3, 2e-3, 1.5e-3, 1e-4, 0.0])
    zeros = np.zeros((5, 3))
    tracker.observe_many(t[:1], zeros[:1], zeros[:1], tip[:1], np.zeros(1))
    tracker.observe_many(t[1:], zeros[1:], zeros[1:], tip[1:], np.zeros(4), stepped=True)
    summary = tracker.finish(0, 1.0, False)
    assert summary.steps == 4
    assert summary.tip_settle_time_s == t[2] + 1e-3
    assert summary.max_tip_deflection_m == 2e-3

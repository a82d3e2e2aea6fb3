"""VelocityFilter.update_many: bit for bit the per-sample updates, compiled or not."""

import numpy as np
import pytest

from flexbeam_observer import velocity_filter
from flexbeam_observer.velocity_filter import VelocityFilter


@pytest.fixture(params=['compiled', 'python'])
def path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    if request.param == 'python':
        monkeypatch.setattr(velocity_filter, '_COMPILED', [None])
    elif velocity_filter._compiled_run() is None:
        pytest.skip('numba not installed')
    return str(request.param)


def test_batch_equals_the_per_sample_updates(path: str, rng: np.random.Generator) -> None:
    for _ in range(10):
        count = 400
        # Mostly 1 ms with stamp jitter (the cached transition), some other intervals.
        dts = np.where(rng.random(count) < 0.1, rng.uniform(1e-4, 5e-3, count),
                       1e-3 * (1.0 + rng.normal(0.0, 1e-11, count)))
        positions = np.cumsum(rng.normal(0.0, 0.01, (count, 3)), axis=0)
        single, batch = VelocityFilter(50.0, positions[0]), VelocityFilter(50.0, positions[0])
        expected = np.array([single.update(float(dt), p) for dt, p in zip(dts, positions,
                                                                           strict=True)])
        split = int(rng.integers(0, count))
        got = np.concatenate((batch.update_many(dts[:split], positions[:split]),
                              batch.update_many(dts[split:], positions[split:])))
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(batch.rate, single.rate)
        # The state carries on: a further single update agrees too.
        np.testing.assert_array_equal(batch.update(1e-3, positions[-1] + 0.1),
                                      single.update(1e-3, positions[-1] + 0.1))


def test_ramp_gives_its_slope(path: str) -> None:
    # The filter is unbiased for a ramp: after the transient the rate is the slope.
    t = np.arange(1, 2001) * 1e-3
    positions = np.outer(t, [0.5, -1.0, 2.0])
    rates = VelocityFilter(50.0, np.zeros(3)).update_many(np.full(t.size, 1e-3), positions)
    np.testing.assert_allclose(rates[-1], [0.5, -1.0, 2.0], rtol=1e-9)

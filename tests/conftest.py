"""Shared test fixtures: seeded randomness, strict floating point, a Hypothesis CI profile."""

from collections.abc import Iterator
import os

from hypothesis import HealthCheck, settings
import numpy as np
import pytest

# Repeatable on noisy shared machines: no deadline, derandomised, no example database.
settings.register_profile(
    'ci', deadline=None, derandomize=True, database=None, max_examples=50,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile('dev', deadline=None, max_examples=50)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so a failing draw can be reproduced."""
    return np.random.default_rng(0)


@pytest.fixture(autouse=True)
def _strict_floating_point() -> Iterator[None]:
    # NaNs and overflows fail loudly; underflow (e.g. exp of a large negative) is normal.
    old = np.seterr(all='raise', under='ignore')
    yield
    np.seterr(**old)

"""Metrics against closed forms (flexbeam_observer.metrics)."""

import math

import numpy as np
import pytest

from flexbeam_observer.metrics import beam_rms, error_metrics, magnitude, settling_time


def test_exponential_decay_matches_closed_forms() -> None:
    # e(t) = e0 exp(-a t): stays within x·e0 after ln(1/x)/a; RMS² = e0² (1 − e^{−2aT}) / (2aT).
    e0, a, duration = 0.0866, 1.3, 10.0
    t = np.linspace(0.0, duration, 10_001)
    m = error_metrics('θ̃', 'rad', t, e0 * np.exp(-a * t))
    rms = e0 * math.sqrt((1.0 - math.exp(-2.0 * a * duration)) / (2.0 * a * duration))
    assert m.rms == pytest.approx(rms, rel=1e-6)
    assert m.max == pytest.approx(e0)
    assert m.initial == pytest.approx(e0)
    assert m.t_max == 0.0
    assert m.final == pytest.approx(e0 * math.exp(-a * duration))
    # Linear interpolation of an exponential between samples 1 ms apart: error O(dt²·a).
    assert m.t_5pct == pytest.approx(math.log(20.0) / a, abs=1e-6)
    assert m.t_1pct == pytest.approx(math.log(100.0) / a, abs=1e-6)


def test_vector_error_uses_the_norm_and_oscillation_uses_the_last_exit() -> None:
    # A decaying oscillation crosses the band many times; only the last exit counts. The
    # envelope e^{−t} of |cos| reaches 5 % at ln 20 = 3.0 s, the last peak above it is earlier.
    t = np.linspace(0.0, 8.0, 80_001)
    e = np.exp(-t) * np.cos(2.0 * np.pi * 5.0 * t)
    vec = np.stack([0.6 * e, 0.8 * e], axis=1)
    m = error_metrics('θ̃', 'rad', t, vec)
    assert m.max == pytest.approx(1.0)
    assert math.log(20.0) - 0.1 < m.t_5pct <= math.log(20.0)
    assert m.t_1pct is not None
    assert math.log(100.0) - 0.1 < m.t_1pct <= math.log(100.0)


def test_growing_error_has_no_settling_time() -> None:
    t = np.linspace(0.0, 1.0, 11)
    m = error_metrics('ũ(t,l)', 'm', t, t**2)
    assert m.t_5pct is None
    assert m.t_1pct is None
    assert m.max == m.final == 1.0


def test_zero_error_settles_at_once() -> None:
    t = np.linspace(0.0, 1.0, 5)
    assert settling_time(t, np.zeros(5), 0.0) == 0.0


def test_length_mismatch_is_rejected() -> None:
    with pytest.raises(ValueError, match='3 times for 2'):
        error_metrics('x', 'm', np.arange(3.0), np.zeros(2))


def test_beam_rms_of_a_polynomial_shape() -> None:
    # u(r) = c r²: ∫₀ˡ c² r⁴ dr / l = c² l⁴ / 5; trapezoid error on 201 points is < 1e-4 relative.
    r = np.linspace(0.0, 1.0, 201)
    u = np.stack([2e-3 * r**2, -1e-3 * r**2])
    assert beam_rms(r, u) == pytest.approx(
        [2e-3 / math.sqrt(5.0), 1e-3 / math.sqrt(5.0)], rel=1e-4
    )


def test_norm_and_trapezoid_are_numpy_and_scipy_bit_for_bit() -> None:
    # metrics computes ‖e‖ and the trapezoidal rule itself (no scipy.integrate import): the
    # same numbers as np.linalg.norm and scipy.integrate.trapezoid, on uneven sample times.
    from scipy.integrate import trapezoid

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 10_001))
    e = rng.standard_normal((t.size, 3)) * np.exp(-t)[:, None]
    mag = np.linalg.norm(e, axis=1)
    np.testing.assert_array_equal(magnitude(e), mag)
    m = error_metrics('θ̃', 'rad', t, e)
    assert m.rms == math.sqrt(trapezoid(mag**2, t) / (t[-1] - t[0]))
    r = np.sort(rng.uniform(0.0, 0.6, 21))
    u = rng.standard_normal((50, r.size)) * 1e-3
    np.testing.assert_array_equal(
        beam_rms(r, u), np.sqrt(trapezoid(u**2, r, axis=-1) / (r[-1] - r[0]))
    )

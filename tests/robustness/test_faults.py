"""The fault pipeline against exact and statistical expectations (flexbeam_sim.faults)."""

import math

from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pytest

from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.faults import ActuationFaults, FaultParams, FaultPipeline, MeasurementFaults

H = 1e-3
finite3 = arrays(np.float64, 3, elements=st.floats(-1e6, 1e6))


def run(faults: MeasurementFaults, theta: np.ndarray, dtheta: np.ndarray | None = None):
    """Feed a trajectory theta[k] (k periods); return the delivered samples (None = nothing)."""
    dtheta = np.zeros_like(theta) if dtheta is None else dtheta
    return [
        faults.sample(k * H, theta[k], dtheta[k], np.full(3, float(k))) for k in range(len(theta))
    ]


@given(finite3, finite3, finite3)
def test_everything_off_passes_values_through_bit_for_bit(theta, dtheta, tau):
    pipeline = FaultPipeline(FaultParams(), H)
    assert not pipeline.params.measurement_faults_on
    assert not pipeline.params.actuation_faults_on
    sample = pipeline.measurement.sample(0.25, theta, dtheta, tau)
    assert sample is not None
    assert sample.t == 0.25
    assert sample.position.tobytes() == theta.tobytes()
    assert sample.velocity.tobytes() == dtheta.tobytes()
    assert sample.effort.tobytes() == tau.tobytes()
    assert pipeline.actuation.apply(tau).tobytes() == tau.tobytes()


def test_position_and_velocity_noise_have_the_configured_sigma_per_joint():
    sigma_p = np.array([1e-3, 2e-3, 0.0])
    sigma_v = np.array([0.0, 0.05, 0.1])
    n = 20000
    faults = MeasurementFaults(
        FaultParams(position_noise_std=sigma_p, velocity_noise_std=sigma_v), H
    )
    samples = run(faults, np.ones((n, 3)), np.full((n, 3), 2.0))
    pos = np.array([s.position for s in samples]) - 1.0
    vel = np.array([s.velocity for s in samples]) - 2.0
    for err, sigma in ((pos, sigma_p), (vel, sigma_v)):
        # Sample std of n Gaussian draws has relative standard error 1/sqrt(2n) = 0.5 %.
        np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.025, atol=0.0)
        assert np.all(np.abs(err.mean(axis=0)) <= 5 * sigma / math.sqrt(n))


def test_quantisation_rounds_to_the_nearest_count():
    counts = 4096
    resolution = 2 * math.pi / counts
    theta = np.linspace(-3.0, 3.0, 3 * 999).reshape(-1, 3)
    faults = MeasurementFaults(FaultParams(encoder_counts_per_rev=counts), H)
    pos = np.array([s.position for s in run(faults, theta)])
    np.testing.assert_allclose(pos / resolution, np.round(pos / resolution), atol=1e-9)
    assert np.max(np.abs(pos - theta)) <= resolution / 2 + 1e-15


def test_velocity_from_difference_is_exact_on_a_ramp_and_unbiased_when_quantised():
    omega = np.array([0.3, -1.1, 2.0])
    n = 5000
    theta = omega * (np.arange(n)[:, None] * H)
    exact = MeasurementFaults(FaultParams(velocity_from_difference=True), H)
    vel = np.array([s.velocity for s in run(exact, theta)])
    np.testing.assert_array_equal(vel[0], np.zeros(3))  # no previous sample yet
    np.testing.assert_allclose(vel[1:], np.broadcast_to(omega, (n - 1, 3)), rtol=1e-8)
    coarse = MeasurementFaults(
        FaultParams(velocity_from_difference=True, encoder_counts_per_rev=2**16), H
    )
    vel_q = np.array([s.velocity for s in run(coarse, theta)])
    step = 2 * math.pi / 2**16 / H
    # Each difference is a whole number of counts per period; their mean telescopes to ω.
    np.testing.assert_allclose(vel_q / step, np.round(vel_q / step), atol=1e-6)
    np.testing.assert_allclose(vel_q[1:].mean(axis=0), omega, atol=step / n * 2)


@pytest.mark.parametrize('delay', [1, 2, 5])
def test_measurement_delay_delivers_the_sample_of_d_periods_ago_with_its_stamp(delay):
    theta = np.arange(60.0).repeat(3).reshape(-1, 3)
    samples = run(MeasurementFaults(FaultParams(measurement_delay_periods=delay), H), theta)
    assert samples[:delay] == [None] * delay
    for k in range(delay, len(theta)):
        sample = samples[k]
        assert sample is not None
        assert sample.t == pytest.approx((k - delay) * H)
        np.testing.assert_array_equal(sample.position, theta[k - delay])
        np.testing.assert_array_equal(sample.effort, np.full(3, float(k - delay)))


def test_independent_drops_have_the_configured_rate():
    p, n = 0.1, 20000
    faults = MeasurementFaults(FaultParams(drop_probability=p, seed=3), H)
    lost = np.array([s is None for s in run(faults, np.zeros((n, 3)))])
    assert faults.dropped == lost.sum()
    assert abs(lost.mean() - p) < 5 * math.sqrt(p * (1 - p) / n)


def test_bursts_drop_whole_runs_of_the_configured_length():
    p, length, n = 0.01, 5, 40000
    faults = MeasurementFaults(FaultParams(drop_probability=p, drop_burst_length=length), H)
    lost = np.array([s is None for s in run(faults, np.zeros((n, 3)))]).astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], lost, [0]))))
    runs = edges[1::2] - edges[::2]
    assert runs.size > 50
    assert np.all(runs[:-1] % length == 0)  # back-to-back bursts merge into multiples
    expected = p * length / (1 + p * (length - 1))
    assert abs(lost.mean() - expected) < 0.25 * expected


def test_streams_are_independent_and_seeded():
    theta = np.zeros((2000, 3))
    noise = FaultParams(position_noise_std=np.full(3, 1e-3), seed=7)
    with_drops = FaultParams(position_noise_std=np.full(3, 1e-3), seed=7, drop_probability=0.2)
    base = run(MeasurementFaults(noise, H), theta)
    dropped = run(MeasurementFaults(with_drops, H), theta)
    again = run(MeasurementFaults(noise, H), theta)
    other = run(
        MeasurementFaults(FaultParams(position_noise_std=np.full(3, 1e-3), seed=8), H), theta
    )
    for a, b in zip(base, dropped, strict=True):
        if b is not None:  # drops do not shift the noise sequence
            np.testing.assert_array_equal(a.position, b.position)
    assert all(np.array_equal(a.position, b.position) for a, b in zip(base, again, strict=True))
    assert not np.array_equal(base[0].position, other[0].position)


def test_torque_delay_and_saturation():
    act = ActuationFaults(
        FaultParams(torque_delay_periods=2, actuator_torque_limits=np.array([1.0, 0.0, 2.0]))
    )
    commands = [np.array([k, -100.0 * k, -k]) for k in range(1, 6)]
    applied = [act.apply(tau) for tau in commands]
    np.testing.assert_array_equal(applied[0], np.zeros(3))
    np.testing.assert_array_equal(applied[1], np.zeros(3))
    np.testing.assert_array_equal(applied[2], [1.0, -100.0, -1.0])  # joint 2 unlimited
    np.testing.assert_array_equal(applied[3], [1.0, -200.0, -2.0])
    np.testing.assert_array_equal(applied[4], [1.0, -300.0, -2.0])
    assert act.saturated == 2  # periods in which a limit clipped


def test_realistic_preset_switches_every_fault_on():
    params = load_parameters(preset_params_file('realistic'), [])
    pipeline = FaultPipeline.from_parameters(params)
    assert pipeline.params.measurement_faults_on
    assert pipeline.params.actuation_faults_on
    assert pipeline.params.encoder_counts_per_rev == 2**20
    assert params['beam.damping_ratio'] == 0.005  # a real beam; the undamped one diverges
    defaults = FaultPipeline.from_parameters(load_parameters(None, []))
    assert not defaults.params.measurement_faults_on
    assert not defaults.params.actuation_faults_on

"""A synthetic run shaped like the paper scenario, for tests that need no simulator.

Joint angles approach θd exponentially; the beam rings in its first two clamped-free modes
(shapes 1 − cos-like, r² r³ polynomials are enough here) with decaying amplitude; the
"estimate" starts offset and converges. No physics is claimed: only shapes and sizes.
"""

import numpy as np

from flexbeam_observer.series import BeamSeries, JointSeries, RunSeries, TimeSeries, WrenchSeries

THETA0 = np.array([2.2, 1.7, 0.2])
THETA_D = np.array([2.3, 1.8, 0.1])


def synthetic_run(
    duration: float = 10.0, rate_hz: float = 1000.0, field_rate_hz: float = 100.0, points: int = 21
) -> RunSeries:
    """Return a RunSeries with every part filled."""
    t = np.arange(round(duration * rate_hz) + 1) / rate_hz
    decay = np.exp(-1.5 * t)[:, None]
    theta = THETA_D + (THETA0 - THETA_D) * decay
    dtheta = -1.5 * (THETA0 - THETA_D) * decay
    obs = np.exp(-0.9 * t)[:, None]
    theta_hat = theta + 0.05 * obs * np.cos(3.0 * t)[:, None]
    dtheta_hat = dtheta - 0.05 * obs * np.sin(3.0 * t)[:, None]
    effort = -np.array([50.0, 20.0, 12.0]) * (theta - THETA_D) - 45.0 * dtheta
    tf = np.arange(round(duration * field_rate_hz) + 1) / field_rate_hz
    r = np.linspace(0.0, 1.0, points)
    shape = (r / r[-1]) ** 2 * (3.0 - r / r[-1]) / 2.0
    amp = 5e-3 * np.exp(-0.6 * tf) * np.sin(25.3 * tf)
    amp_hat = amp * (1.0 - np.exp(-1.2 * tf))
    u = amp[:, None] * shape
    u_hat = amp_hat[:, None] * shape
    u_dot = np.gradient(u, tf, axis=0)
    u_dot_hat = np.gradient(u_hat, tf, axis=0)
    ei = 20.0
    moment = ei * 3.0 * amp
    shear = -ei * 3.0 * amp
    return RunSeries(
        joint_names=('joint1', 'joint2', 'joint3'),
        joints=JointSeries(t, theta, dtheta, effort),
        command=TimeSeries(t, effort),
        estimate_joints=JointSeries(t, theta_hat, dtheta_hat, None),
        truth_beam=BeamSeries(tf, r, u, u_dot),
        estimate_beam=BeamSeries(tf, r, u_hat, u_dot_hat),
        truth_tip=TimeSeries(tf, u[:, -1]),
        estimate_tip=TimeSeries(tf, u_hat[:, -1]),
        truth_wrench=WrenchSeries(tf, moment, shear),
        estimate_wrench=WrenchSeries(
            tf, moment * (1.0 - np.exp(-1.2 * tf)), shear * (1.0 - np.exp(-1.2 * tf))
        ),
    )

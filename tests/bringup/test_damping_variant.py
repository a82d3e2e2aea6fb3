"""The damping variant against PD + G in the embedded loop, both with the observer online.

Issue 4's target: the time for |u(t,l)| to fall and stay below 1 mm at least halved, with the
joint tracking no worse than PD + G's. "No worse" (docs/controller.md): ‖e‖ = ‖θ − θd‖ falls
and stays below 1 % of ‖e(0)‖ no later, and ‖e(10 s)‖ is no larger, than with PD + G, in the
real ``flexbeam sil`` loop (observer online, one period of delay), without saturation.

The 3 s runs always run: the tip criterion is decided by then, and the 1 % settling time
(≈ 3.65 s) is taken from the 3 s run continued by the linearised loop through the observer
(:func:`observed_loop_state`), which reproduces the nonlinear one within a few ms (measured:
PD + G 3.659 s hybrid vs 3.657 s nonlinear). ``--runslow`` adds the full 10 s nonlinear runs.
"""

import numpy as np
import pytest

from flexbeam_controller.design.beam_gains import observed_loop_map, observed_loop_state
from flexbeam_controller.design.poles import loop_response, settling_time

from .loop_runs import Run, run_loop

NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'
DURATION = 3.0
RATE = 1000.0


@pytest.fixture(scope='module')
def runs() -> tuple[Run, Run]:
    return run_loop([NO_K3], DURATION), run_loop([NO_K3, 'controller.variant:=damping'],
                                                 DURATION)


def joint_error(run: Run) -> np.ndarray:
    return np.asarray(np.linalg.norm(run.x[:, :3] - run.loop.controller.theta_d, axis=1))


def error_settling(error: np.ndarray) -> float:
    return settling_time(error, RATE, 0.01 * float(error[0]))


def continued_error(run: Run, total: float = 10.0) -> np.ndarray:
    # ‖e‖ of the run, then of the linearised loop through the observer from its last state.
    loop = run.loop
    ctl, model = loop.controller, loop.controller.model
    est = loop.estimate
    assert est is not None
    x_hat = np.concatenate((est.theta, est.q, est.dtheta, est.dq))
    zmap, _ = observed_loop_map(model, run.params, ctl.beam_gain)
    washing = ctl.beam_gain is not None and ctl.washout_gain > 0.0
    z = observed_loop_state(model, ctl.theta_d, loop.plant.state, loop.held, x_hat,
                            ctl.gravity_torque(ctl.theta_d),
                            ctl.washout_state if washing else None)
    _, err = loop_response(model, zmap, z, round((total - DURATION) * RATE) + 1)
    return np.concatenate((joint_error(run), err[1:]))


def test_tip_settles_at_least_twice_as_fast(runs: tuple[Run, Run]) -> None:
    # Measured: |u(t,l)| < 1 mm from 0.478 s (PD + G) and from 0.214 s (damping): −55 %.
    pd, damped = runs
    assert pd.summary.tip_settle_time_s == pytest.approx(0.478, abs=0.01)
    assert damped.summary.tip_settle_time_s <= 0.5 * pd.summary.tip_settle_time_s
    assert damped.summary.saturation_count == 0


def test_joint_tracking_no_worse(runs: tuple[Run, Run]) -> None:
    pd, damped = runs
    e_pd, e_damped = continued_error(pd), continued_error(damped)
    assert error_settling(e_pd) == pytest.approx(3.657, abs=0.005)
    assert error_settling(e_damped) <= error_settling(e_pd)
    assert e_damped[-1] <= e_pd[-1]


@pytest.mark.slow
def test_joint_tracking_no_worse_over_10s() -> None:
    # The definition itself: 10 s nonlinear runs (measured in docs/controller.md).
    pd = run_loop([NO_K3], 10.0)
    damped = run_loop([NO_K3, 'controller.variant:=damping'], 10.0)
    e_pd, e_damped = joint_error(pd), joint_error(damped)
    assert error_settling(e_damped) <= error_settling(e_pd)
    assert e_damped[-1] <= e_pd[-1]
    assert damped.summary.tip_settle_time_s <= 0.5 * pd.summary.tip_settle_time_s

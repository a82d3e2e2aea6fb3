"""The observer over the paper scenario (10 s, 1 kHz, paper preset, no noise).

Plant and observer share the model (paper preset, N = 8); the plant is held by PD + G on its
true state, the observer starts with θ̂(0) = θ(0) + 0.05 rad per joint, û = ∂û/∂t = 0.
"""

import numpy as np
from observer_scenario import ObserverRecord, decay_rate, parameters, settling_time
import pytest

from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams

SIGNALS = ('theta', 'dtheta', 'field', 'tip', 'moment', 'shear')

#: The paper's claim: "the estimate angles and angle velocities could converge ... within 4 s".
PAPER_CLAIM_S = 4.0


def _observer(*overrides: str) -> Observer:
    params = parameters(*overrides)
    return Observer(ArmBeamModel(ModelParams.from_parameters(params, scope='observer')), params)


@pytest.mark.parametrize('signal', SIGNALS)
def test_every_error_decays(paper_run: ObserverRecord, signal: str) -> None:
    # θ̃, dθ̃/dt, ‖ũ(t,·)‖, ũ(t,l), EI ũ''(t,0), EI ũ'''(t,0): the last second's largest value is
    # a small fraction of the peak. Measured: 0.05 % (θ̃), 0.06 %, 0.01 %, 0.01 %, 0.6 %
    # (moment) and 5 % (shear). The root shear is the slowest: its error is carried by the
    # high beam modes (force summation weighs q̈_j ~ ω_j² q_j), whose error poles decay at
    # 0.13-0.3 1/s.
    values = getattr(paper_run, signal)
    last_second = values[paper_run.t >= paper_run.t[-1] - 1.0]
    assert last_second.max() < (0.1 if signal == 'shear' else 0.01) * values.max()
    # ... and it keeps falling: the last second is below the one before.
    t_end = paper_run.t[-1]
    previous = values[(paper_run.t >= t_end - 2.0) & (paper_run.t < t_end - 1.0)]
    assert last_second.max() < previous.max()


def test_convergence_times_against_the_paper_claim(paper_run: ObserverRecord) -> None:
    # Times for ‖θ̃‖ and ‖dθ̃/dt‖ to stay below 5 % and 1 % of their peak (θ̃: the initial
    # error ‖(0.05, 0.05, 0.05)‖ = 0.0866 rad). Measured: θ̃ 3.44 s / 5.79 s, dθ̃/dt 3.90 s /
    # 6.00 s. So "within 4 s" holds for a 5 % criterion and not for 1 %: at 4 s ‖θ̃‖ is still
    # 3.0 % of its initial value (model notes 11 #23).
    t = paper_run.t
    for name in ('theta', 'dtheta'):
        values = getattr(paper_run, name)
        t5 = settling_time(t, values, 0.05, values.max())
        t1 = settling_time(t, values, 0.01, values.max())
        assert t5 < PAPER_CLAIM_S < t1, (name, t5, t1)
        assert t1 < 7.0
    at_claim = paper_run.theta[np.searchsorted(t, PAPER_CLAIM_S)] / paper_run.theta[0]
    assert 0.02 < at_claim < 0.04


def test_measured_decay_rates_match_the_error_poles(paper_run: ObserverRecord) -> None:
    # After the arm has settled the error system is LTI, ė = A e (A at θd, θ̇ = 0). Projected on
    # the eigenvectors of A, each modal amplitude must decay at the real part of its pole. The
    # slowest pole (beam mode 8, -0.131 1/s) is excited weakly by a joint offset but is there:
    # its amplitude between 4 s and 9 s decays at the predicted rate.
    observer = _observer()
    matrix = observer.error_matrix(observer.config.design_positions)
    poles, vectors = np.linalg.eig(matrix)
    t = paper_run.t
    c4 = np.linalg.solve(vectors, paper_run.error[np.searchsorted(t, 4.0)])
    c9 = np.linalg.solve(vectors, paper_run.error[np.searchsorted(t, 9.0)])
    slowest = int(np.argmax(poles.real))
    measured = np.log(abs(c4[slowest]) / abs(c9[slowest])) / 5.0
    assert measured == pytest.approx(-poles[slowest].real, rel=0.10)
    assert observer.error_poles().slowest_decay_rate == pytest.approx(-poles[slowest].real)
    # ‖θ̃‖ itself is dominated late by the slowest pole with a large joint component: the real
    # pole near -0.71 1/s; its measured late rate agrees within 10 %.
    real_poles = poles[np.abs(poles.imag) < 1e-9].real
    joint_pole = -real_poles.max()
    assert decay_rate(t, paper_run.theta, 6.0, 10.0) == pytest.approx(joint_pole, rel=0.10)


def test_error_energy_along_the_trajectory(paper_run: ObserverRecord) -> None:
    # Eq. 37 claims dEa/dt = -θ̃̇ᵀ kd θ̃̇ <= 0. The exact derivative has the extra, indefinite
    # term -(p·q̃̇) θ̃̇ᵀ W(θ) θ̇ (model notes 11 #17; checked pointwise in
    # test_observer_exactness). Along the paper scenario that term never wins: Ea sampled at
    # 1 kHz is non-increasing to round-off, and falls by more than 6 decades in 10 s.
    energy = paper_run.energy
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < 1e-6 * energy[0]


def test_injected_variant_converges_faster(paper_run: ObserverRecord,
                                           injected_run: ObserverRecord) -> None:
    # Same plant run. The injected design guarantees a decay rate >= 1 1/s for every error
    # pole (its slowest is 2.39 1/s against 0.13 1/s). Measured 1 % times of ‖θ̃‖: 5.79 s
    # (paper) and 1.88 s (injected), a ratio of 3.1. The injected observer moves its beam
    # estimate harder at first (peak field error 3× the paper's), so for the beam errors the
    # ratio is taken on magnitudes: from 4 s on each is below a fifth of the paper's.
    t = paper_run.t
    t_paper = settling_time(t, paper_run.theta, 0.01, paper_run.theta[0])
    t_injected = settling_time(t, injected_run.theta, 0.01, injected_run.theta[0])
    assert t_paper / t_injected > 2.5, (t_paper, t_injected)
    late = t >= PAPER_CLAIM_S
    for name in SIGNALS:
        ratio = getattr(injected_run, name)[late].max() / getattr(paper_run, name)[late].max()
        assert ratio < 0.2, (name, ratio)
    # Late decay of ‖θ̃‖ at the injected slowest pole (3-6 s, before round-off is reached).
    rate = _observer('observer.variant:=injected').error_poles().slowest_decay_rate
    assert decay_rate(t, injected_run.theta, 3.0, 6.0) == pytest.approx(rate, rel=0.10)

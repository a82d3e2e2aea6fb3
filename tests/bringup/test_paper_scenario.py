"""The paper's scenario in the embedded loop (paper preset, 1 kHz, one period of delay).

The closed-loop figures are for PD + G (k3 = 0) with the observer running online: the paper's
raw k3 = 10 makes this sampled loop diverge (``test_paper_k3_diverges_at_1khz``,
docs/controller.md); with the k3 gain's F̂ low-passed (the default) it converges
(``test_filtered_k3_converges_at_1khz``).
"""

import numpy as np
import pytest

from flexbeam_controller.design.poles import closed_loop_poles, sampled_closed_loop_poles

from .loop_runs import Run, run_loop

NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'


@pytest.fixture(scope='module')
def paper_pd() -> Run:
    return run_loop([NO_K3], 10.0)


def test_theta_reaches_target(paper_pd: Run) -> None:
    # θ(0) − θd = (−0.1, −0.1, 0.1): ‖e(0)‖ = 0.173 rad. Measured: 2.5e-4 rad at 5 s and
    # 5.3e-6 rad at 10 s (slowest rigid closed-loop pole ≈ −1.09 1/s: e^{−10.9} ≈ 1.8e-5).
    e = np.linalg.norm(paper_pd.x[:, :3] - paper_pd.loop.controller.theta_d, axis=1)
    assert e[0] == pytest.approx(np.sqrt(0.03))
    assert e[5000] < 1e-3
    assert e[-1] < 2e-5
    assert paper_pd.summary.final_error_rad == pytest.approx(e[-1])
    assert paper_pd.summary.saturation_count == 0


def test_tip_deflection_decays(paper_pd: Run) -> None:
    # Peak 4.6 mm in the first 0.2 s; below 0.1 mm after 4 s. The residual is the slowly
    # growing high mode of the delayed loop (test_poles), ~1e-5 m, not the first mode.
    tip = np.abs(paper_pd.tip)
    assert 3e-3 < tip.max() < 6e-3
    assert tip[4000:].max() < 1e-4
    assert paper_pd.summary.tip_settle_time_s < 0.6


def test_observer_converges(paper_pd: Run) -> None:
    # ‖θ̂ − θ‖ starts at ‖(0.05, 0.05, 0.05)‖ = 0.0866 rad; measured 0.0026 rad (3 %) at 4 s
    # and 4.1e-5 rad at 10 s: the paper's "within 4 s" holds only for a 5 % criterion.
    err = np.linalg.norm(paper_pd.theta_hat - paper_pd.x[:, :3], axis=1)
    assert err[0] == pytest.approx(0.05 * np.sqrt(3))
    assert 0.01 * err[0] < err[4000] < 0.05 * err[0]
    assert err[-1] < 1e-3 * err[0]
    assert paper_pd.summary.observer_error_rad_4s == pytest.approx(err[4000])


def test_closed_loop_energy_does_not_increase(paper_pd: Run) -> None:
    # E_p = ½∫(ρż² + EI u''²) + ½ėᵀMė + ½eᵀk1e (notes 4.3) = model energy − link gravity
    # potential + ½eᵀk1e; Ė_p = −ėᵀk2ė ≤ 0 in continuous time. The sampled loop (ZOH, one
    # period of delay) adds O(h) work: measured, the positive increments sum to 7.4e-4 J,
    # 0.2 % of E_p(0) = 0.41 J, and E_p never exceeds its running minimum by more than 6e-4 J.
    m, ctl = paper_pd.loop.plant_model, paper_pd.loop.controller
    zero = np.zeros(m.n_modes)
    e = paper_pd.x[:, :3] - ctl.theta_d
    energy = np.array([m.energy(x) - m.potential_energy(x[:3], zero) for x in paper_pd.x])
    energy = energy + 0.5 * np.einsum('ki,i,ki->k', e, ctl.k1, e)
    assert energy[0] == pytest.approx(0.5 * (50 + 20 + 12) * 0.01)
    increments = np.diff(energy)
    assert increments[increments > 0].sum() < 5e-3 * energy[0]
    assert np.max(energy - np.minimum.accumulate(energy)) < 2e-3 * energy[0]
    assert energy[-1] < 1e-3 * energy[0]


def test_first_mode_decays_at_its_closed_loop_pole() -> None:
    # Start at θd with the beam bent in its first mode (1 mm tip): the free response is the
    # closed-loop first beam mode, |u(t,l)| ∝ e^{Re λ1 t}. Fit the envelope (peaks per
    # period) over 0.1-1.5 s and compare with Re λ1 of the linearised sampled loop.
    run = run_loop([NO_K3, 'sim.initial_positions:=[2.3, 1.8, 0.1]',
                    'sim.initial_tip_deflection:=0.001'], 1.5, beam_source='truth')
    m, ctl = run.loop.plant_model, run.loop.controller
    upper = sampled_closed_loop_poles(m, ctl, 1000.0)
    first = upper[(upper.imag > 5) & (upper.imag < 100)]
    assert first.size == 1
    continuous = closed_loop_poles(m, ctl)
    assert first[0] == pytest.approx(continuous[np.argmin(np.abs(continuous - first[0]))],
                                     abs=0.2)
    period = 2 * np.pi / first[0].imag
    t, tip = run.t, np.abs(run.tip)
    peaks_t, peaks = [], []
    for start in np.arange(0.1, 1.5 - period, period):
        window = (t >= start) & (t < start + period)
        k = np.argmax(tip[window])
        peaks_t.append(t[window][k])
        peaks.append(tip[window][k])
    rate = np.polyfit(peaks_t, np.log(peaks), 1)[0]
    assert rate == pytest.approx(first[0].real, rel=0.05)


def test_paper_k3_diverges_at_1khz() -> None:
    # Finding (docs/controller.md): eq. 51 with Table 2's k3 = 10 in a 1 kHz loop with one
    # period of delay diverges — with the true beam state as well as with the observer's F̂.
    run = run_loop(['controller.k3_filter_hz:=0.0'], 0.8, beam_source='truth')
    assert run.summary.saturation_count > 100
    assert run.summary.max_tip_deflection_m > 0.02


@pytest.mark.parametrize('source', ['observer', 'truth'])
def test_filtered_k3_converges_at_1khz(source: str) -> None:
    # The default discretisation (F̂ of the k3 gain low-passed at 2 Hz) keeps Table 2's
    # k3 = 10 and converges. Measured over 2 s: no saturation, peak |u(t,l)| 4.36 mm
    # (observer) / 4.75 mm (truth) against PD + G's 4.60 mm, ‖e(2 s)‖ ≈ 1.4e-2 rad.
    run = run_loop([], 2.0, beam_source=source)
    assert run.summary.saturation_count == 0
    assert run.summary.max_tip_deflection_m < 5e-3
    assert np.max(np.abs(run.tip[1500:])) < 1e-3
    e = np.linalg.norm(run.x[:, :3] - run.loop.controller.theta_d, axis=1)
    assert e[-1] < 0.1 * e[0]

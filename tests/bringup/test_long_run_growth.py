"""`flexbeam sil` says when the closed loop grows (issue 14 item 2), once, and goes on.

The default scenario's beam modes 5-6 (201, 301 Hz) grow at +0.31 1/s in the 1 kHz loop
with one period of delay (docs/controller.md, "Long runs"): |u(t, l)| rises from 1.2e-5 m at
5 s to 1.1 mm at 20 s and the k3 term then collapses the loop at ≈ 24 s. The runs here use
the compiled loop where numba is available (≈ 1 s for 22 s of simulated time), the Python
path otherwise.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from flexbeam_bringup.cli import main
from flexbeam_bringup.summary import SummaryTracker
from flexbeam_controller.growth import GrowthEvent
from flexbeam_msgs_py.params.files import preset_params_file


def _sil(capsys: pytest.CaptureFixture[str], tmp_path: Path,
         *args: str) -> tuple[int, str, str, dict[str, object]]:
    summary = tmp_path / 'summary.json'
    code = main(['sil', '--no-bag', '--no-progress', '--summary-json', str(summary), *args])
    out, err = capsys.readouterr()
    return code, out, err, json.loads(summary.read_text())


def test_the_default_scenarios_growth_is_reported_once_and_the_run_goes_on(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err, summary = _sil(capsys, tmp_path, '--duration', '22')
    assert code == 0
    warnings = err.splitlines()
    assert len(warnings) == 1
    assert warnings[0].startswith('flexbeam sil: warning: sustained growth of |u(t,l)| from '
                                  't = 5 s')
    # Began where the first mode's transient fell below the growing modes (the envelope's
    # minimum, window [5, 6) s); seen when the envelope passed 1 mm, in the window [20, 21) s.
    assert summary['growth_onset_s'] == 5.0
    assert summary['growth_detected_s'] == 21.0
    assert summary['growth_rate_per_s'] == pytest.approx(0.31, abs=0.03)
    assert summary['stopped_on_growth'] is False
    assert summary['steps'] == 22000  # the run went on
    assert 'sustained growth          of |u(t,l)| from 5 s' in out


def test_stop_on_growth_ends_the_run_at_the_detection(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err, summary = _sil(capsys, tmp_path, '--duration', '30', '--stop-on-growth')
    assert code == 1
    assert len(err.splitlines()) == 1
    assert summary['stopped_on_growth'] is True
    assert summary['interrupted'] is False
    # Detected at 21 s; the loop stops within a compiled chunk (100 periods) or a period.
    assert 21.0 <= float(summary['simulated_time_s']) <= 21.1  # type: ignore[arg-type]
    assert summary['saturation_count'] == 0  # stopped before the k3 term's collapse
    assert 'run stopped there' in out


def test_a_fast_divergence_is_reported_within_seconds(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    # realistic.yaml without its beam damping: three periods of loop delay make a mode
    # near 770 rad/s grow at +1.53 1/s (docs/robustness.md); |u(t,l)| passes 3 cm by 3 s, the
    # torques saturate and the envelope stops rising after 5 s. Python path (faults on).
    code, _out, err, summary = _sil(capsys, tmp_path, '--duration', '3.5', '--params-file',
                                    str(preset_params_file('realistic')),
                                    '-p', 'beam.damping_ratio:=0.0')
    assert code == 0
    assert 'sustained growth of |u(t,l)| from t = 0 s' in err
    assert (summary['growth_onset_s'], summary['growth_detected_s']) == (0.0, 3.0)


@pytest.mark.parametrize('overrides', [
    [],                                      # the paper scenario's 10 s: transient only
    ['-p', 'beam.damping_ratio:=0.001'],     # 30 s: the high modes decay
], ids=['paper-10s', 'damped-30s'])
def test_converging_runs_report_no_growth(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                          overrides: list[str]) -> None:
    duration = '30' if overrides else '10'
    code, out, err, summary = _sil(capsys, tmp_path, '--duration', duration, *overrides)
    assert code == 0
    assert err == ''
    assert summary['growth_onset_s'] is None
    assert 'sustained growth          none' in out


def test_blocks_and_single_samples_detect_the_same_growth() -> None:
    # The Python path feeds the tracker sample by sample, the compiled loop in blocks.
    t = np.arange(25001) * 1e-3
    tip = 1e-5 * np.exp(0.31 * t) * np.sin(2 * np.pi * 200.0 * t)
    zeros = np.zeros((t.size, 3))
    seen: list[GrowthEvent] = []
    one, many = SummaryTracker(np.zeros(3), seen.append), SummaryTracker(np.zeros(3), seen.append)
    for k in range(t.size):
        one.observe(float(t[k]), zeros[k], zeros[k], float(tip[k]), 0.0)
    for k in range(0, t.size, 1000):
        many.observe_many(t[k:k + 1000], zeros[k:k + 1000], zeros[k:k + 1000],
                          tip[k:k + 1000], np.zeros(t[k:k + 1000].size))
    assert len(seen) == 2
    assert seen[0] == seen[1]
    assert one.finish(0, 1.0, False) == many.finish(0, 1.0, False)
    assert one.finish(0, 1.0, False).growth_onset_s == 0.0

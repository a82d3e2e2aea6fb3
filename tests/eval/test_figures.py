"""Figures from arrays (flexbeam_observer.figures) on a synthetic run."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexbeam_msgs_py.errors import MessageError
from flexbeam_observer.figures import write_figures
from flexbeam_observer.series import beam_error

from .synthetic import synthetic_run

ALL_FIGURES = [
    'fig2_joints.png',
    'fig3_tip_deflection.png',
    'fig4_root_strain.png',
    'fig5_root_shear.png',
    'fig6_deformation.png',
    'fig7_deformation_error.png',
    'fig8_torques.png',
]
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def test_every_figure_is_written_as_a_png(tmp_path: Path) -> None:
    written = write_figures(synthetic_run(duration=2.0), tmp_path / 'figs')
    assert [p.name for p in written] == ALL_FIGURES
    for path in written:
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE)
        # Small enough for the repository's docs/figures, big enough to hold a drawing.
        assert 5_000 < len(data) < 400_000


def test_a_bag_without_reference_skips_only_the_error_figure(tmp_path: Path) -> None:
    run = replace(synthetic_run(duration=1.0), truth_beam=None, truth_tip=None, truth_wrench=None)
    names = [p.name for p in write_figures(run, tmp_path)]
    assert 'fig7_deformation_error.png' not in names
    assert len(names) == len(ALL_FIGURES) - 1


def test_mismatched_sample_points_are_reported() -> None:
    run = synthetic_run(duration=0.1)
    truth, beam = run.truth_beam, run.estimate_beam
    assert truth is not None
    assert beam is not None
    with pytest.raises(MessageError, match='different sample points'):
        beam_error(truth, replace(beam, r=beam.r[:-1], u=beam.u[:, :-1]))


def test_beam_error_at_equal_stamps_is_the_interpolated_error() -> None:
    # The shortcut at equal stamps must give the numbers of the interpolation it skips.
    run = synthetic_run(duration=0.5)
    truth, beam = run.truth_beam, run.estimate_beam
    assert truth is not None
    assert beam is not None
    assert np.array_equal(truth.t, beam.t)
    interpolated = np.column_stack(
        [np.interp(truth.t, beam.t, beam.u[:, k]) for k in range(truth.r.size)]) - truth.u
    np.testing.assert_array_equal(beam_error(truth, beam), interpolated)
    # Shifted by half a step, the estimate is interpolated linearly between its samples.
    shifted = replace(beam, t=beam.t + 0.5 * (beam.t[1] - beam.t[0]))
    error = beam_error(truth, shifted)
    k = 3
    middle = 0.5 * (beam.u[k - 1] + beam.u[k])
    np.testing.assert_allclose(error[k], middle - truth.u[k], rtol=0.0, atol=1e-15)

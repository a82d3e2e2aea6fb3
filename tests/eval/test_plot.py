"""`flexbeam plot` on the paper bag: every figure file produced, non-empty."""

from pathlib import Path
import subprocess
import sys

from .test_figures import ALL_FIGURES, PNG_SIGNATURE


def test_plot_writes_every_figure_of_the_paper_bag(paper_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / 'figs'
    result = subprocess.run(
        [sys.executable, '-m', 'flexbeam_bringup.cli', 'plot', str(paper_bag), '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(ALL_FIGURES)
    for name in ALL_FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE)
        assert len(data) > 5_000

"""The recorded run the eval tests work on: bags/paper/ when committed, else a short sil run."""

from pathlib import Path
import subprocess
import sys

import pytest

from .bags import rewrite_bag

REPO = Path(__file__).resolve().parents[2]
PAPER_BAG = REPO / 'bags' / 'paper'
SHORT_S = 0.15
"""Seconds of the run the offline tests evaluate (the observer is causal: the first 0.15 s of
the 10 s paper bag give the same estimates as the whole run does over that span)."""


@pytest.fixture(scope='session')
def paper_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """bags/paper/, or (before it is committed) a 0.5 s `flexbeam sil` run of the same scenario."""
    if (PAPER_BAG / 'metadata.yaml').exists():
        return PAPER_BAG
    bag = tmp_path_factory.mktemp('sil') / 'paper'
    subprocess.run(
        [
            sys.executable,
            '-m',
            'flexbeam_bringup.cli',
            'sil',
            '--duration',
            '0.5',
            '--bag',
            str(bag),
            '--no-progress',
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=900,
    )
    return bag


@pytest.fixture(scope='session')
def short_bag(paper_bag: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first SHORT_S seconds of the paper bag, every topic, parameters kept."""
    return rewrite_bag(paper_bag, tmp_path_factory.mktemp('short') / 'paper', until_s=SHORT_S)

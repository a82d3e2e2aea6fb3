"""What colcon installs under ``share/``: each package's setup.py ``data_files``, evaluated.

setup.py globs relative to its own directory, so it is run there with ``setuptools.setup``
replaced by a recorder; nothing is built.
"""

import contextlib
from pathlib import Path
import runpy
from typing import Any
from unittest import mock

SRC = Path(__file__).resolve().parents[1] / 'src'


def data_files(pkg: str) -> dict[str, Path]:
    """Installed path relative to the prefix (``share/<pkg>/...``) → source file."""
    captured: dict[str, Any] = {}
    with contextlib.chdir(SRC / pkg), mock.patch('setuptools.setup', captured.update):
        runpy.run_path(str(SRC / pkg / 'setup.py'))
    return {f'{directory}/{Path(source).name}': SRC / pkg / source
            for directory, sources in captured['data_files'] for source in sources}

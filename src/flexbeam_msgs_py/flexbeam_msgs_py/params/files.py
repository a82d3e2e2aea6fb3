"""The params files flexbeam ships, and the one resolver of a params-file argument.

The two presets live in this package, ``flexbeam_msgs_py/config/<name>.yaml``, beside the
schema they are written in (the lowest layer: every package and launch file may use them):

* ``paper``: every schema parameter at its default, the paper's scenario (generated from the
  schema: ``python tools/param_table.py --write``);
* ``realistic``: the paper scenario with the faults of a typical robot (docs/robustness.md).

colcon installs them to ``share/flexbeam_msgs_py/config/``, found through the ament index (as
the launch files' ``FindPackageShare('flexbeam_msgs_py')`` does); colcon and pip install them as
package data too, found through :mod:`importlib.resources` where there is no ROS. Both copies
are installed from the one source file.
"""

import importlib.resources
from pathlib import Path

from flexbeam_msgs_py.errors import ParameterError

#: The params-file presets, by the name ``--params-file NAME`` takes (not ``model.preset``).
PARAMS_FILE_PRESETS = ('paper', 'realistic')

_PACKAGE = 'flexbeam_msgs_py'


def preset_params_file(name: str) -> Path:
    """Return the installed file of a preset: the ament index's copy on ROS, else package data.

    ``<share>/flexbeam_msgs_py/config/<name>.yaml`` when ament_index_python knows the package (a
    colcon install), else the file inside this Python package (pip). ParameterError if ``name``
    is not one of :data:`PARAMS_FILE_PRESETS`, or its file is installed nowhere.
    """
    if name not in PARAMS_FILE_PRESETS:
        msg = f'params file preset {name!r}: one of {", ".join(PARAMS_FILE_PRESETS)}'
        raise ParameterError(msg)
    candidates = [Path(str(importlib.resources.files(_PACKAGE))) / 'config' / f'{name}.yaml']
    share = _ament_share()
    if share is not None:
        candidates.insert(0, share / 'config' / f'{name}.yaml')
    for path in candidates:
        if path.is_file():
            return path
    msg = (f'params file preset {name!r}: not installed (looked at '
           f'{", ".join(map(str, candidates))})')
    raise ParameterError(msg)


def params_file_path(value: str | Path) -> Path:
    """Resolve a ``--params-file`` argument: a preset name or a path (not checked to exist).

    A bare preset name (``paper``, ``realistic``) is that preset's installed file
    (:func:`preset_params_file`); anything else is a path, as given (a file named like a preset in
    the current directory is ``./paper``).
    """
    return preset_params_file(str(value)) if str(value) in PARAMS_FILE_PRESETS else Path(value)


def _ament_share() -> Path | None:
    # On ROS only: ament_index_python ships with ROS 2, and knows the package in a colcon
    # install; pip installs have neither.
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(_PACKAGE))
    except PackageNotFoundError:
        return None

"""The shipped params-file presets and the one resolver of ``--params-file``."""

from pathlib import Path
import sys
import types

import pytest

from flexbeam_bringup.cli import main
import flexbeam_msgs_py
from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.files import (
    PARAMS_FILE_PRESETS,
    params_file_path,
    preset_params_file,
)
from flexbeam_msgs_py.params.schema import load_parameters

# The imported package's own copy (src/ in a pip install, site-packages in a colcon one).
PACKAGE_DATA = Path(flexbeam_msgs_py.__file__).parent / 'config'


@pytest.mark.parametrize('name', PARAMS_FILE_PRESETS)
def test_each_preset_resolves_to_its_file_in_the_package_data(
        name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # Without ROS, importlib.resources finds the file inside the installed package.
    monkeypatch.setitem(sys.modules, 'ament_index_python', None)
    assert preset_params_file(name) == PACKAGE_DATA / f'{name}.yaml'
    assert params_file_path(name) == PACKAGE_DATA / f'{name}.yaml'


def test_the_realistic_preset_differs_from_the_defaults_by_name() -> None:
    assert dict(load_parameters('paper')) == dict(load_parameters())
    assert load_parameters('realistic')['faults.measurement_delay_periods'] == 1


def test_anything_else_is_a_path_as_given(tmp_path: Path) -> None:
    assert params_file_path('./paper') == Path('./paper')
    assert params_file_path(tmp_path / 'paper') == tmp_path / 'paper'
    assert params_file_path('paper.yaml') == Path('paper.yaml')


def test_an_unknown_name_is_one_parameter_error_naming_the_presets() -> None:
    with pytest.raises(ParameterError, match=r"preset 'nope': one of paper, realistic"):
        preset_params_file('nope')
    with pytest.raises(ParameterError, match=r'params file nope: cannot read .*presets: paper, '
                                             r'realistic'):
        load_parameters('nope')


def _fake_ament_index(monkeypatch: pytest.MonkeyPatch, share: Path | None) -> None:
    # ament_index_python's API, answering for flexbeam_msgs_py with `share` (None: unknown).
    class PackageNotFoundError(KeyError):
        pass

    def get_package_share_directory(package: str) -> str:
        if share is None or package != 'flexbeam_msgs_py':
            raise PackageNotFoundError(package)
        return str(share)

    module = types.ModuleType('ament_index_python.packages')
    module.PackageNotFoundError = PackageNotFoundError  # type: ignore[attr-defined]
    module.get_package_share_directory = get_package_share_directory  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, 'ament_index_python', types.ModuleType('ament_index_python'))
    monkeypatch.setitem(sys.modules, 'ament_index_python.packages', module)


def test_on_ros_the_ament_index_copy_is_used(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    share = tmp_path / 'share' / 'flexbeam_msgs_py'
    (share / 'config').mkdir(parents=True)
    (share / 'config' / 'paper.yaml').write_bytes((PACKAGE_DATA / 'paper.yaml').read_bytes())
    _fake_ament_index(monkeypatch, share)
    assert preset_params_file('paper') == share / 'config' / 'paper.yaml'
    # Not installed there: the package data.
    assert preset_params_file('realistic') == PACKAGE_DATA / 'realistic.yaml'


def test_a_ros_install_without_the_package_falls_back_to_package_data(
        monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_ament_index(monkeypatch, None)
    assert preset_params_file('paper') == PACKAGE_DATA / 'paper.yaml'


def test_the_cli_takes_a_preset_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['modes', '--params-file', 'realistic', '-p', 'beam.modes:=2', '--json']) == 0
    capsys.readouterr()
    assert main(['modes', '--params-file', 'nope', '--json']) == 2
    assert 'presets: paper, realistic' in capsys.readouterr().err

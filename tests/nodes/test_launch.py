"""The launch files, run against a stand-in of ``launch``/``launch_ros`` (no ROS here).

The stand-in records what the launch file builds; the test checks the nodes (package and
executable exist as console scripts), their parameters, the robot description and the
``ros2 bag record`` command.
"""

import importlib.util
from pathlib import Path
import re
import shutil
import sys
import types
from typing import Any

import pytest

from flexbeam_msgs_py.markers import BEAM_MARKERS
from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_msgs_py.params.schema import build_parameters, parse_params_text, read_params_file
from flexbeam_msgs_py.topics import ESTIMATE_CONTROL, TOPICS, absolute
from tests.installed_data import data_files

SRC = Path(__file__).parents[2] / 'src'
PARAMS = preset_params_file('paper')


class _Entity:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs


class _LaunchConfiguration(_Entity):
    def perform(self, context: dict[str, str]) -> str:
        return context[self.args[0]]


class _FindPackageShare(_Entity):
    #: A prefix holding what setup.py's data_files install (set by ``fake_launch``).
    prefix = Path()

    def perform(self, context: dict[str, str]) -> str:
        return str(self.prefix / 'share' / self.args[0])


class _PathJoinSubstitution(_Entity):
    def perform(self, context: dict[str, str]) -> str:
        return '/'.join(p if isinstance(p, str) else p.perform(context) for p in self.args[0])


class _IfCondition(_Entity):
    def evaluate(self, context: dict[str, str]) -> bool:
        return self.args[0].perform(context) == 'true'


class _UnlessCondition(_IfCondition):
    def evaluate(self, context: dict[str, str]) -> bool:
        return not super().evaluate(context)


class _PackageNotFoundError(KeyError):
    pass


#: Packages the stand-in ament index has (robot_state_publisher unless a test removes it).
_INSTALLED = {'robot_state_publisher'}


def _package_prefix(name: str) -> str:
    if name not in _INSTALLED:
        raise _PackageNotFoundError(name)
    return '/opt/ros/jazzy'


@pytest.fixture
def fake_launch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for setup in SRC.glob('*/setup.py'):
        for installed, source in data_files(setup.parent.name).items():
            (tmp_path / installed).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, tmp_path / installed)
    monkeypatch.setattr(_FindPackageShare, 'prefix', tmp_path)
    names = {
        'launch': {'LaunchDescription': _Entity},
        'launch.actions': {'DeclareLaunchArgument': _Entity, 'ExecuteProcess': _Entity,
                           'LogInfo': _Entity, 'OpaqueFunction': _Entity},
        'ament_index_python': {},
        'ament_index_python.packages': {'PackageNotFoundError': _PackageNotFoundError,
                                        'get_package_prefix': _package_prefix},
        'launch.conditions': {'IfCondition': _IfCondition, 'UnlessCondition': _UnlessCondition},
        'launch.substitutions': {'LaunchConfiguration': _LaunchConfiguration,
                                 'PathJoinSubstitution': _PathJoinSubstitution},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Entity},
        'launch_ros.substitutions': {'FindPackageShare': _FindPackageShare},
    }
    for name, attrs in names.items():
        module = types.ModuleType(name)
        for attr, value in attrs.items():
            setattr(module, attr, value)
        monkeypatch.setitem(sys.modules, name, module)


def _load(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _console_scripts() -> set[tuple[str, str]]:
    found = set()
    for setup in SRC.glob('*/setup.py'):
        for exe in re.findall(r"'(\w+) = [\w.]+:\w+'", setup.read_text(encoding='utf-8')):
            found.add((setup.parent.name, exe))
    return found


def _recorded_command(description: Any, context: dict[str, str]) -> list[str]:
    for entity in description.args[0]:
        function = entity.kwargs.get('function')
        if function is None:
            continue
        for action in function(context):
            if 'cmd' in action.kwargs:
                return list(action.kwargs['cmd'])
    raise AssertionError('no ExecuteProcess')


def _nodes(description: Any, split: str = 'false') -> list[Any]:
    """The nodes the launch starts with ``split:=<split>``."""
    return [e for e in description.args[0] if 'package' in e.kwargs
            and (e.kwargs.get('condition') is None
                 or e.kwargs['condition'].evaluate({'split': split}))]


@pytest.mark.parametrize(('split', 'loop'), [
    ('false', {('flexbeam_controller', 'observer_controller')}),
    ('true', {('flexbeam_observer', 'observer'), ('flexbeam_controller', 'controller')})])
def test_sil_launch_starts_the_loop_without_a_clock_subscription(
        split: str, loop: set[tuple[str, str]], fake_launch: None) -> None:
    # Default: the plant and the combined observer_controller; split:=true: three nodes.
    description = _load(SRC / 'flexbeam_sim' / 'launch' / 'sil.launch.py')
    nodes = _nodes(description, split)
    started = {(n.kwargs['package'], n.kwargs['executable']) for n in nodes}
    assert started == {('flexbeam_sim', 'plant')} | loop
    assert started <= _console_scripts()
    for node in nodes:
        params_file, overrides = node.kwargs['parameters']
        assert params_file.args == ('params_file',)
        # Time is the stamps' and the steady clock's: no /clock callback per period.
        assert overrides == {'use_sim_time': False}
    arguments = {e.args[0]: e.kwargs['default_value'] for e in description.args[0]
                 if e.args and isinstance(e.args[0], str)}
    assert set(arguments) == {'params_file', 'split', 'record', 'bag'}
    default = arguments['params_file'].perform({})
    assert Path(default).is_file()  # share/flexbeam_msgs_py/config/paper.yaml


def test_sil_launch_publishes_the_urdf_and_records_every_contract_topic(
        fake_launch: None) -> None:
    description = _load(SRC / 'flexbeam_sim' / 'launch' / 'sil.launch.py')
    functions = [e.kwargs['function'] for e in description.args[0] if 'function' in e.kwargs]
    context = {'bag': 'bags/run1', 'record': 'true', 'params_file': str(PARAMS)}
    rsp = next(a for f in functions for a in f(context) if 'package' in a.kwargs)
    assert rsp.kwargs['package'] == 'robot_state_publisher'
    description_xml = rsp.kwargs['parameters'][0]['robot_description']
    assert description_xml.lstrip().startswith('<?xml')
    assert '<robot name="flexbeam">' in description_xml
    cmd = _recorded_command(description, context)
    assert cmd[:6] == ['ros2', 'bag', 'record', '-s', 'mcap', '--use-sim-time']
    assert cmd[6:8] == ['-o', 'bags/run1']
    # The observer's parameters, as flexbeam sil stores them, for flexbeam eval.
    assert cmd[8] == '--custom-data'
    key, value = cmd[9].split('=')  # rosbag2 splits at every '='
    assert key == 'flexbeam.parameters'
    assert build_parameters(parse_params_text(value)) == build_parameters(
        read_params_file(PARAMS))
    # The contract, the observer's state per sample (eval starts from it) and the markers.
    assert cmd[10] == '--topics'
    assert set(cmd[11:]) == ({absolute(t.name) for t in TOPICS}
                             | {absolute(BEAM_MARKERS.name), absolute(ESTIMATE_CONTROL.name)})
    assert '-o' not in _recorded_command(description, {**context, 'bag': ''})


def test_sil_launch_records_without_parameters_from_a_bad_params_file(
        fake_launch: None, tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    beam:\n      modes: -1\n', encoding='utf-8')
    description = _load(SRC / 'flexbeam_sim' / 'launch' / 'sil.launch.py')
    cmd = _recorded_command(description, {'bag': '', 'record': 'true', 'params_file': str(bad)})
    assert '--custom-data' not in cmd
    assert '/joint_states' in cmd


@pytest.mark.parametrize(('split', 'loop'), [
    ('false', {('flexbeam_controller', 'observer_controller')}),
    ('true', {('flexbeam_observer', 'observer'), ('flexbeam_controller', 'controller')})])
def test_hardware_launch_runs_observer_and_controller_on_wall_time(
        split: str, loop: set[tuple[str, str]], fake_launch: None) -> None:
    description = _load(SRC / 'flexbeam_observer' / 'launch' / 'hardware.launch.py')
    nodes = _nodes(description, split)
    started = {(n.kwargs['package'], n.kwargs['executable']) for n in nodes}
    assert started == loop
    assert started <= _console_scripts()
    for node in nodes:
        assert node.kwargs['parameters'][1] == {'use_sim_time': False}
    cmd = _recorded_command(description, {'bag': '', 'record': 'true'})
    assert cmd[:5] == ['ros2', 'bag', 'record', '-s', 'mcap']
    assert '/clock' not in cmd
    assert '/flexbeam/truth/beam' not in cmd
    assert '/joint_states' in cmd
    assert '/effort_controller/commands' in cmd


def test_sil_launch_runs_without_robot_state_publisher(fake_launch: None,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    # A minimal ROS 2 install (the one the loop was measured on has none): say so, run on.
    monkeypatch.setattr(sys.modules[__name__], '_INSTALLED', set())
    description = _load(SRC / 'flexbeam_sim' / 'launch' / 'sil.launch.py')
    functions = [e.kwargs['function'] for e in description.args[0] if 'function' in e.kwargs]
    actions = [a for f in functions for a in f({'bag': '', 'record': 'false',
                                                   'params_file': str(PARAMS)})]
    assert not any(a.kwargs.get('package') == 'robot_state_publisher' for a in actions)
    assert any('robot_state_publisher is not installed' in a.kwargs.get('msg', '')
               for a in actions)


@pytest.mark.parametrize('launch', ['flexbeam_sim/launch/sil.launch.py',
                                    'flexbeam_observer/launch/hardware.launch.py'])
def test_launch_default_params_file_is_the_installed_paper_preset(
        launch: str, fake_launch: None) -> None:
    # The presets' one home is flexbeam_msgs_py's share/ (the ament index on ROS).
    description = _load(SRC / launch)
    default = next(e.kwargs['default_value'] for e in description.args[0]
                   if e.args and e.args[0] == 'params_file').perform({})
    assert default.endswith('/share/flexbeam_msgs_py/config/paper.yaml')
    assert Path(default).read_bytes() == preset_params_file('paper').read_bytes()

"""The five ament_python packages, the root pyproject and the layering rule agree.

colcon builds from ``src/<pkg>/{package.xml,setup.py,setup.cfg}``; pip installs from the root
``pyproject.toml``. These tests keep the two descriptions of the same packages consistent; the
import graph is checked by test_import_graph.py.
"""

import ast
from pathlib import Path
import tomllib
import xml.etree.ElementTree as ET

import pytest

from flexbeam_msgs_py.params.files import PARAMS_FILE_PRESETS
from tests.installed_data import data_files

ROOT = Path(__file__).resolve().parents[2]
# Lowest first; each may depend only on those before it.
LAYERS = ('flexbeam_msgs_py', 'flexbeam_sim', 'flexbeam_observer', 'flexbeam_controller',
          'flexbeam_bringup')
EXECUTABLES = {
    'flexbeam_sim': {'plant': 'flexbeam_sim.executables:plant'},
    'flexbeam_observer': {'observer': 'flexbeam_observer.executables:observer'},
    'flexbeam_controller': {
        'controller': 'flexbeam_controller.executables:controller',
        'observer_controller': 'flexbeam_controller.executables:observer_controller',
    },
    'flexbeam_bringup': {'flexbeam': 'flexbeam_bringup.cli:main'},
    'flexbeam_msgs_py': {},
}


def setup_call(pkg: str) -> dict[str, ast.expr]:
    tree = ast.parse((ROOT / 'src' / pkg / 'setup.py').read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name) and n.func.id == 'setup']
    assert len(calls) == 1
    return {kw.arg: kw.value for kw in calls[0].keywords if kw.arg}


def test_root_is_not_a_colcon_package() -> None:
    # colcon-ros needs package.xml, colcon-python-setup-py setup.py, colcon-core
    # setup.py + setup.cfg: none may exist at the root, or colcon stops descending there.
    for name in ('package.xml', 'setup.py', 'setup.cfg', 'COLCON_IGNORE'):
        assert not (ROOT / name).exists(), name
    assert sorted(p.parent.name for p in (ROOT / 'src').glob('*/package.xml')) == sorted(LAYERS)


@pytest.mark.parametrize('pkg', LAYERS)
def test_package_xml_format_3_ament_python(pkg: str) -> None:
    root = ET.parse(ROOT / 'src' / pkg / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    assert root.findtext('export/build_type') == 'ament_python'
    assert root.find('buildtool_depend') is None
    exec_depends = {e.text for e in root.findall('exec_depend')}
    below = set(LAYERS[:LAYERS.index(pkg)])
    assert {d for d in exec_depends if d and d.startswith('flexbeam_')} == below
    assert (ROOT / 'src' / pkg / 'resource' / pkg).is_file()
    assert (ROOT / 'src' / pkg / pkg / '__init__.py').is_file()


@pytest.mark.parametrize('pkg', LAYERS)
def test_setup_cfg_installs_scripts_under_lib_pkg(pkg: str) -> None:
    # ros2 run looks for <prefix>/lib/<pkg>/<executable>; underscore keys only.
    text = (ROOT / 'src' / pkg / 'setup.cfg').read_text()
    assert text == (f'[develop]\nscript_dir=$base/lib/{pkg}\n'
                    f'[install]\ninstall_scripts=$base/lib/{pkg}\n')


@pytest.mark.parametrize('pkg', LAYERS)
def test_setup_py_name_and_entry_points(pkg: str) -> None:
    kwargs = setup_call(pkg)
    source = (ROOT / 'src' / pkg / 'setup.py').read_text()
    assert f"package_name = '{pkg}'" in source
    scripts = ast.literal_eval(kwargs['entry_points']).get('console_scripts', [])
    parsed = dict(s.replace(' ', '').split('=', 1) for s in scripts)
    assert parsed == EXECUTABLES[pkg]


def test_pyproject_installs_every_package_and_the_command() -> None:
    config = tomllib.loads((ROOT / 'pyproject.toml').read_text())
    assert config['project']['scripts'] == {'flexbeam': 'flexbeam_bringup.cli:main'}
    where = config['tool']['setuptools']['packages']['find']['where']
    assert where == [f'src/{pkg}' for pkg in LAYERS]
    deps = {d.split('>')[0].split('=')[0] for d in config['project']['dependencies']}
    assert deps == {'numpy', 'scipy', 'pyyaml'}


@pytest.mark.parametrize('pkg', LAYERS)
def test_only_node_modules_import_rclpy(pkg: str) -> None:
    offenders = []
    for path in sorted((ROOT / 'src' / pkg / pkg).rglob('*.py')):
        # The nodes' modules, and the rclpy wiring they share in flexbeam_msgs_py.node.
        if path.name.endswith('_node.py') or path.parent.name == 'node':
            continue
        tree = ast.parse(path.read_text(encoding='utf-8'))
        # Imports inside a function are allowed (the converters in qos.py and messages.py).
        for node in tree.body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                modules = ([a.name for a in node.names] if isinstance(node, ast.Import)
                           else [node.module or ''])
                offenders += [f'{path.name}: {m}' for m in modules if m.split('.')[0] == 'rclpy']
    assert not offenders


def test_no_symlinks_under_src() -> None:
    # A symlink breaks in a release tarball, a Docker build copying one package, on Windows.
    assert [str(p.relative_to(ROOT)) for p in (ROOT / 'src').rglob('*') if p.is_symlink()] == []


@pytest.mark.parametrize('pkg', LAYERS)
def test_only_flexbeam_msgs_py_installs_params_files(pkg: str) -> None:
    # Their one home: flexbeam_msgs_py/config/, to share/flexbeam_msgs_py/config/ (colcon).
    installed = {path for path in data_files(pkg) if path.endswith('.yaml')}
    expected = ({f'share/{pkg}/config/{name}.yaml' for name in PARAMS_FILE_PRESETS}
                if pkg == 'flexbeam_msgs_py' else set())
    assert installed == expected
    for path, source in data_files(pkg).items():
        assert source.is_file(), path
        assert not source.is_symlink(), path


def test_pyproject_installs_the_presets_as_package_data() -> None:
    config = tomllib.loads((ROOT / 'pyproject.toml').read_text())
    patterns = config['tool']['setuptools']['package-data']['flexbeam_msgs_py']
    package = ROOT / 'src' / 'flexbeam_msgs_py' / 'flexbeam_msgs_py'
    found = {p.name for pattern in patterns for p in package.glob(pattern)}
    assert found == {f'{name}.yaml' for name in PARAMS_FILE_PRESETS}

"""Importing flexbeam changes no setting; each entry point sets one BLAS thread before numpy.

Run in subprocesses with the BLAS variables removed from the environment (this session's
conftest set them).
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from flexbeam_msgs_py.blas_threads import BLAS_THREAD_VARIABLES

ROOT = Path(__file__).resolve().parents[2]
DOUBLE = ROOT / 'tests' / 'nodes' / 'rclpy_double'

# Records the BLAS variables at the moment numpy is first imported, then runs an entry point.
PROBE = """
import importlib, json, os, sys
seen = {}

class Probe:
    def find_spec(self, name, path=None, target=None):
        if name == 'numpy' and not seen:
            seen.update({v: os.environ.get(v) for v in VARIABLES})

sys.meta_path.insert(0, Probe())
module, function = sys.argv[1].split(':')
status = getattr(importlib.import_module(module), function)(sys.argv[2:])
print(json.dumps({'status': status, 'seen': seen}))
"""


def clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    env['PYTHONPATH'] = os.pathsep.join([str(DOUBLE), *filter(None, [env.get('PYTHONPATH')])])
    return {**env, **extra}


def run_python(code: str, *args: str, **extra: str) -> str:
    done = subprocess.run([sys.executable, '-c', code, *args], env=clean_env(**extra),
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_importing_flexbeam_leaves_the_environment_unchanged() -> None:
    code = ('import os; before = dict(os.environ)\n'
            'import flexbeam_msgs_py, flexbeam_sim, flexbeam_observer, flexbeam_controller\n'
            'import flexbeam_bringup, flexbeam_bringup.cli, flexbeam_sim.model\n'
            'import flexbeam_controller.controller, flexbeam_observer.observer\n'
            'print(dict(os.environ) == before)')
    assert run_python(code).strip() == 'True'


@pytest.mark.parametrize(('entry', 'args'), [
    ('flexbeam_bringup.cli:main', ['modes', '-p', 'beam.modes:=2', '--json']),
    ('flexbeam_sim.executables:plant', ['--ros-args', '-p', 'beam.modes:=2']),
    ('flexbeam_observer.executables:observer', ['--ros-args', '-p', 'beam.modes:=2']),
    ('flexbeam_controller.executables:controller', ['--ros-args', '-p', 'beam.modes:=2']),
    ('flexbeam_controller.executables:observer_controller',
     ['--ros-args', '-p', 'beam.modes:=2']),
])
def test_entry_points_set_one_blas_thread_before_numpy_loads(entry: str, args: list[str]) -> None:
    code = f'VARIABLES = {BLAS_THREAD_VARIABLES!r}\n' + PROBE
    result = json.loads(run_python(code, entry, *args).strip().splitlines()[-1])
    assert result['status'] == 0
    assert result['seen'] == dict.fromkeys(BLAS_THREAD_VARIABLES, '1')


def test_a_users_own_setting_wins() -> None:
    code = f'VARIABLES = {BLAS_THREAD_VARIABLES!r}\n' + PROBE
    out = run_python(code, 'flexbeam_bringup.cli:main', 'modes', '-p', 'beam.modes:=2',
                     '--json', OPENBLAS_NUM_THREADS='2')
    assert json.loads(out.strip().splitlines()[-1])['seen']['OPENBLAS_NUM_THREADS'] == '2'

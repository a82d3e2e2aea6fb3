"""`flexbeam eval` / `flexbeam plot` on broken input: one line naming the problem, exit != 0."""

from pathlib import Path
import subprocess
import sys

import pytest

from .bags import rewrite_bag, write_series_bag
from .synthetic import synthetic_run

ZSTD_MAGIC = bytes.fromhex('28b52ffd')


def flexbeam(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, '-m', 'flexbeam_bringup.cli', *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def assert_one_line_error(result: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert result.returncode != 0
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for needle in needles:
        assert needle in lines[0]


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_series_bag(synthetic_run(duration=0.3), tmp_path_factory.mktemp('b') / 'run')


def test_truncated_mcap(bag: Path, tmp_path: Path) -> None:
    (mcap,) = bag.glob('*.mcap')
    cut = tmp_path / 'cut.mcap'
    data = mcap.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert_one_line_error(flexbeam('eval', cut), 'cut.mcap')


def test_corrupt_chunk(bag: Path, tmp_path: Path) -> None:
    target = rewrite_bag(bag, tmp_path / 'corrupt')
    (mcap,) = target.glob('*.mcap')
    data = bytearray(mcap.read_bytes())
    # Break the zstd frame of the first chunk (its magic number), as a bad disk block would.
    start = data.index(ZSTD_MAGIC)
    data[start : start + 4] = bytes(4)
    mcap.write_bytes(bytes(data))
    assert_one_line_error(flexbeam('eval', target), 'corrupt')


def test_not_a_bag(tmp_path: Path) -> None:
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an mcap file')
    assert_one_line_error(flexbeam('plot', junk, '--out', tmp_path / 'figs'), 'junk.mcap')


def test_missing_bag(tmp_path: Path) -> None:
    assert_one_line_error(flexbeam('eval', tmp_path / 'nothing'), 'does not exist')


def test_missing_topic(bag: Path, tmp_path: Path) -> None:
    other = rewrite_bag(
        bag, tmp_path / 'nojs', lambda t, m: None if t == '/joint_states' else (t, m)
    )
    assert_one_line_error(flexbeam('eval', other), 'no /joint_states topic')


def test_wrong_type(bag: Path, tmp_path: Path) -> None:
    # The torque command recorded as a JointState: right name, wrong type.
    def swap(topic: str, msg: object) -> tuple[str, object] | None:
        if topic == '/effort_controller/commands':
            return None
        if topic == '/flexbeam/estimate/joint_states':
            return '/effort_controller/commands', msg
        return topic, msg

    other = rewrite_bag(bag, tmp_path / 'wrongtype', swap)
    assert_one_line_error(
        flexbeam('eval', other), '/effort_controller/commands', 'sensor_msgs/msg/JointState'
    )


def test_params_file_not_utf8(bag: Path, tmp_path: Path) -> None:
    latin = tmp_path / 'latin1.yaml'
    latin.write_bytes('/**:\n  ros__parameters:\n    gravity: 9.81  # m/s²\n'.encode('latin-1'))
    assert_one_line_error(flexbeam('eval', bag, '--params-file', latin), 'latin1.yaml',
                          'not UTF-8')


def test_bad_parameter_and_bad_sweep(bag: Path) -> None:
    assert_one_line_error(flexbeam('eval', bag, '-p', 'observer.kp:=[1, 2]'), 'observer.kp')
    assert_one_line_error(flexbeam('eval', bag, '--sweep', 'observer.kp'), '--sweep')
    assert_one_line_error(
        flexbeam('eval', bag, '--sweep', 'observer.kp=[1,1,1],[2,2,2]', '--plots', 'x'),
        'without --sweep',
    )


@pytest.mark.parametrize('command', ['plot', 'eval', 'sil'])
def test_missing_matplotlib_is_one_line_before_the_work(command: str, bag: Path,
                                                        tmp_path: Path) -> None:
    # Without the plot extra every command that draws says so first (no traceback, no run).
    args = {'plot': ['plot', bag, '--out', tmp_path / 'figs'],
            'eval': ['eval', bag, '--plots', tmp_path / 'figs'],
            'sil': ['sil', '--duration', '0.01', '--bag', tmp_path / 'bag', '--plots',
                    tmp_path / 'figs']}
    hide = ('import importlib.util, sys; find = importlib.util.find_spec; '
            'importlib.util.find_spec = lambda name, *a: None if name == "matplotlib" '
            'else find(name, *a); from flexbeam_bringup.cli import main; '
            'sys.exit(main(sys.argv[1:]))')
    result = subprocess.run([sys.executable, '-c', hide, *map(str, args[command])],
                            capture_output=True, text=True, timeout=300, check=False)
    assert_one_line_error(result, "pip install 'flexbeam[plot]'")
    assert result.stdout == ''
    assert not (tmp_path / 'figs').exists()
    assert not (tmp_path / 'bag').exists()


def test_a_bag_without_stored_parameters_is_evaluated_with_a_warning_naming_them(
    bag: Path,
) -> None:
    # No custom_data (a ros2 bag record bag, or one repaired without its parameters): eval
    # runs, and says loudly which parameters it took instead of the run's.
    for extra, values in (((), ('beam.modes=8', 'observer.kp=[22.0, 17.0, 8.0]')),
                          (('-p', 'beam.modes:=4'), ('beam.modes=4', '-p given'))):
        result = flexbeam('eval', bag, '--no-progress', *extra)
        assert result.returncode == 0, result.stderr
        warnings = [line for line in result.stderr.splitlines() if 'warning' in line]
        assert len(warnings) == 1, result.stderr
        assert 'stores no parameters' in warnings[0]
        assert 'sim.rate_hz=1000.0' in warnings[0]
        for value in values:
            assert value in warnings[0]

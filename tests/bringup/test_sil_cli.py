"""`flexbeam sil` as a user runs it: bad command lines, JSON summary, SIGINT/SIGTERM."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from flexbeam_msgs_py.bag.reader import BagReader

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ('flexbeam_msgs_py', 'flexbeam_sim', 'flexbeam_observer', 'flexbeam_controller',
            'flexbeam_bringup')


def sil(*args: str, cwd: Path) -> subprocess.Popen[str]:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(
        [str(ROOT / 'src' / p) for p in PACKAGES] + [env.get('PYTHONPATH', '')])
    env.update(OMP_NUM_THREADS='1', OPENBLAS_NUM_THREADS='1')
    return subprocess.Popen([sys.executable, '-m', 'flexbeam_bringup.cli', 'sil', *args],
                            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.mark.parametrize(('args', 'needle'), [
    (['-p', 'controller.k9:=1'], 'controller.k9'),
    (['-p', 'controller.k1:=[1, 2]'], 'controller.k1'),
    (['-p', 'controller.variant:=fast'], 'controller.variant'),
    (['--duration', '-1'], '--duration'),
    (['--duration', 'ten'], '--duration'),
    (['--params-file', 'missing.yaml'], 'missing.yaml'),
    (['--frobnicate'], 'frobnicate'),
    (['-p', 'beam.flexural_rigidity:=1e30'], 'sim.max_substeps'),
    (['-p', 'controller.variant:=damping', '-p', 'controller.damping.modes:=9'],
     'observer.beam.modes'),
])
def test_bad_command_line_is_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    proc = sil(*args, '--bag', str(tmp_path / 'bag'), cwd=tmp_path)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert not (tmp_path / 'bag').exists()  # nothing is created on a bad command line


def test_plots_without_a_bag_are_refused(tmp_path: Path) -> None:
    proc = sil('--no-bag', '--plots', str(tmp_path / 'figs'), '--duration', '0.01',
               cwd=tmp_path)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert '--plots' in lines[0]
    assert '--no-bag' in lines[0]
    assert not out  # no run, no summary
    assert not (tmp_path / 'figs').exists()


def test_params_file_not_utf8_is_one_line(tmp_path: Path) -> None:
    (tmp_path / 'latin1.yaml').write_bytes(
        '/**:\n  ros__parameters:\n    gravity: 9.81  # m/s²\n'.encode('latin-1'))
    proc = sil('--params-file', 'latin1.yaml', '--no-bag', cwd=tmp_path)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert 'Traceback' not in err
    assert err.strip() == ('flexbeam sil: error: params file latin1.yaml: not UTF-8 text '
                           '(byte 48: invalid start byte)')


def test_existing_bag_needs_overwrite(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('x')
    proc = sil('--duration', '0.01', '--bag', str(bag), cwd=tmp_path)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1
    assert '--overwrite' in err
    proc = sil('--duration', '0.01', '--bag', str(bag), '--overwrite', '--no-progress',
               cwd=tmp_path)
    proc.communicate(timeout=120)
    assert proc.returncode == 0
    assert BagReader(bag).message_counts['/joint_states'] == 11


def test_summary_json_keys(tmp_path: Path) -> None:
    out_json = tmp_path / 'summary.json'
    proc = sil('--duration', '0.05', '--bag', str(tmp_path / 'b'), '--summary-json',
               str(out_json), '-p', 'controller.k3:=[0.0, 0.0, 0.0]', cwd=tmp_path)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert 'final |e|' in out
    summary = json.loads(out_json.read_text())
    for key in ('final_error_rad', 'max_tip_deflection_m', 'final_tip_deflection_m',
                'observer_error_rad_4s', 'observer_error_rad_final', 'saturation_count',
                'real_time_factor', 'interrupted'):
        assert key in summary
    assert summary['interrupted'] is False
    assert summary['observer_error_rad_4s'] is None  # the run is shorter than 4 s
    assert summary['steps'] == 50


@pytest.mark.parametrize(('sig', 'code'), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_closes_the_bag_with_every_step(tmp_path: Path, sig: signal.Signals,
                                               code: int) -> None:
    bag = tmp_path / 'bag'
    out_json = tmp_path / 'summary.json'
    # An hour of simulated time: still running after the wait below even at the compiled
    # loop's real-time factor (≈ 50, i.e. ≈ 70 s of wall time).
    proc = sil('--duration', '3600', '--bag', str(bag), '--summary-json', str(out_json),
               '-p', 'controller.k3:=[0.0, 0.0, 0.0]', cwd=tmp_path)
    # Wait until the run is under way: the MCAP file exists once the bag is open.
    deadline = time.monotonic() + 120
    while not list(bag.glob('*.mcap')) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(3.0)
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert 'Traceback' not in err
    summary = json.loads(out_json.read_text())
    assert summary['interrupted'] is True
    steps = summary['steps']
    assert 0 <= steps < 3_600_000  # ≥ 1 sample whenever the signal came
    counts = BagReader(bag).message_counts
    # Samples k = 0 … steps were taken (the last one before the stop was noticed).
    assert counts['/joint_states'] == steps + 1
    assert counts['/effort_controller/commands'] == steps + 1
    assert counts['/flexbeam/truth/beam'] == len(range(0, steps + 1, 10))
    assert list(BagReader(bag).messages(['/joint_states']))[-1][1] == steps * 1_000_000


def test_ctrl_c_during_start_up_is_one_line(tmp_path: Path) -> None:
    # SIGINT while the modules are imported and the models built (the first ≈ 1-2 s): exit
    # 130 and one line, no traceback (issue 14 item 7), whatever the phase it lands in.
    proc = sil('--duration', '3600', '--no-bag', '--no-progress', cwd=tmp_path)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    # 130, or killed by SIGINT after its one line (CPython's exit when an extension module's
    # import saw the KeyboardInterrupt): a shell reports both as 130.
    assert proc.returncode in (130, -signal.SIGINT), err
    assert 'Traceback' not in err
    assert len(err.strip().splitlines()) <= 1, err


def test_keyboard_interrupt_anywhere_in_the_command_is_exit_130(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from flexbeam_bringup import cli

    def interrupted(*_args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, 'build_parser', interrupted)  # Ctrl-C while importing
    try:
        code = cli.main(['sil', '--no-bag'])
    except KeyboardInterrupt:  # would stop pytest itself
        pytest.fail('KeyboardInterrupt escaped flexbeam main')
    assert code == 130
    assert capsys.readouterr().err == 'flexbeam: interrupted\n'

"""``ros2 launch`` on a real ROS 2: Ctrl-C, and the hookup to a driver that started first.

A terminal's Ctrl-C is a SIGINT to the whole process group: launch and every node get it, and
launch sends each node another one. Here the group is the launch's own session (``setsid``),
signalled with ``killpg``.
"""

import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from tests.ros.node_processes import answered, law_answers

HERE = Path(__file__).parent
START = 60.0  # s of wall time the nodes may take to start
#: Launch argument → the nodes besides the plant: the default one node, or split:=true's two.
LAYOUTS = {'combined': ([], ('observer_controller',)),
           'split': (['split:=true'], ('observer', 'controller'))}


def _launch(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    ros2 = shutil.which('ros2')
    if ros2 is None:
        pytest.skip('no ros2 command (ros2cli) on PATH')
    with log.open('wb') as out:
        return subprocess.Popen([ros2, 'launch', *args], stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(log: Path, text: str, process: subprocess.Popen[bytes], timeout: float) -> None:
    end = time.monotonic() + timeout
    while text not in log.read_text(errors='replace'):
        if process.poll() is not None or time.monotonic() > end:
            msg = f'never saw {text!r}:\n{log.read_text(errors="replace")[-3000:]}'
            raise AssertionError(msg)
        time.sleep(0.1)


def _stop(process: subprocess.Popen[bytes], signum: int, timeout: float = 30.0) -> int:
    os.killpg(process.pid, signum)
    try:
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        raise


@pytest.mark.parametrize('layout', LAYOUTS)
def test_sil_launch_finishes_cleanly_on_ctrl_c(layout: str, tmp_path: Path) -> None:
    arguments, loop = LAYOUTS[layout]
    log = tmp_path / 'launch.log'
    launch = _launch(['flexbeam_sim', 'sil.launch.py', *arguments], log)
    _wait_for(log, 'the loop is closed', launch, START)
    time.sleep(1.0)
    status = _stop(launch, signal.SIGINT)
    text = log.read_text(errors='replace')
    assert status == 0, text[-3000:]
    for node in ('plant', *loop):
        assert re.search(rf'\[INFO\] \[{node}-\d+\]: process has finished cleanly', text), node
    assert 'process has died' not in text
    assert 'Traceback' not in text


def test_sigterm_to_the_launch_group_stops_every_node_without_a_traceback(
        tmp_path: Path) -> None:
    # What systemd or docker does. launch itself only cancels on SIGTERM (it says "using
    # SIGTERM can result in orphaned processes") and reports no exit of its children; each
    # node has the signal too and must be gone, without a traceback.
    log = tmp_path / 'launch.log'
    launch = _launch(['flexbeam_sim', 'sil.launch.py'], log)
    _wait_for(log, 'the loop is closed', launch, START)
    time.sleep(1.0)
    pids = [int(p) for p in re.findall(r'process started with pid \[(\d+)\]',
                                       log.read_text(errors='replace'))]
    assert len(pids) == 2  # the plant and observer_controller
    _stop(launch, signal.SIGTERM)
    end = time.monotonic() + 10.0
    while any(Path(f'/proc/{pid}').exists() for pid in pids) and time.monotonic() < end:
        time.sleep(0.1)
    text = log.read_text(errors='replace')
    assert not any(Path(f'/proc/{pid}').exists() for pid in pids), text[-3000:]
    assert 'Traceback' not in text
    # (Their exit status launch no longer reads: test_node_loop signals each node directly.)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_hardware_launch_takes_over_from_a_driver_started_first(layout: str,
                                                                tmp_path: Path) -> None:
    # A driver that has been publishing for 3 s when the observer and controller come up.
    arguments, loop = LAYOUTS[layout]
    driver_log = tmp_path / 'driver.log'
    with driver_log.open('wb') as out:
        driver = subprocess.Popen([sys.executable, str(HERE / 'standin_driver.py')],
                                  stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        time.sleep(3.0)
        log = tmp_path / 'launch.log'
        launch = _launch(['flexbeam_observer', 'hardware.launch.py', *arguments], log)
        # Split, the controller starts on G(θ) and says when eq. 51 resumes; combined, the
        # estimate of a sample is there when its command is computed, so it starts on eq. 51.
        _wait_for(log, 'eq. 51 resumed' if layout == 'split' else 'carries no velocity',
                  launch, START)
        time.sleep(2.0)
        status = _stop(launch, signal.SIGINT)
    finally:
        driver.send_signal(signal.SIGINT)
        driver.wait(10)
    text = log.read_text(errors='replace')
    assert status == 0, text[-3000:]
    summary = [line for line in text.splitlines()
               if line.startswith(f'[{loop[-1]}-') and 'samples received' in line]
    received, _ = answered(summary[-1])
    law = law_answers(summary[-1])
    # After the start-up (the observer's first estimates), every sample gets eq. 51.
    assert law > 0.9 * received - 500 * 1.0, text[-3000:]
    assert 'Traceback' not in text

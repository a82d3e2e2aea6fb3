"""Run the installed node executables on a real ROS 2 and read what they report at exit.

Shared by `tests/ros` and ``benchmarks/ros_loop.py``. Needs a sourced ROS 2 (rclpy and the
flexbeam packages installed, e.g. a colcon workspace of this repository). The nodes are
started directly from ``install/<pkg>/lib/<pkg>/<exe>``, each in its own process group with
SIGINT at its default (a background job of a non-interactive shell starts with it ignored),
and stopped by SIGINT or SIGTERM sent to each, as a terminal's Ctrl-C or ``ros2 launch`` does.
Their output goes to files (a full pipe would block a node).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import signal
import subprocess
import tempfile
import time

import numpy as np

from flexbeam_msgs_py.params.files import preset_params_file

PARAMS = preset_params_file('paper')

#: Node name → (package, executable).
EXECUTABLES = {
    'plant': ('flexbeam_sim', 'plant'),
    'observer': ('flexbeam_observer', 'observer'),
    'controller': ('flexbeam_controller', 'controller'),
    'observer_controller': ('flexbeam_controller', 'observer_controller'),
}

#: The node loop: three nodes, or the plant and the combined observer_controller node.
LAYOUTS = {
    'split': ('plant', 'observer', 'controller'),
    'combined': ('plant', 'observer_controller'),
}

_PLANT = re.compile(
    r'(?P<steps>\d+) periods \((?P<simulated>[\d.]+) s simulated\) in (?P<wall>[\d.]+) s wall '
    r'since the loop closed \((?P<total>\d+) in all\).*?: (?P<rtf>[\d.]+)x real time, '
    r'(?P<rate>\d+) periods/s; (?P<waits>\d+) periods waited, (?P<lost>\d+) lost to stalls, '
    r'(?P<timeouts>\d+) without their command; at t = (?P<t>[\d.]+) s θ = \[(?P<theta>[^\]]+)\]')
_ANSWERS = re.compile(r'(?P<received>\d+) samples received, (?P<answered>\d+) answered')
_LAW = re.compile(r'(?P<law>\d+) answered by eq\. 51')


def executable(name: str) -> Path:
    """Path of a node's installed executable (``install/<pkg>/lib/<pkg>/<exe>``)."""
    from ament_index_python.packages import get_package_prefix

    package, exe = EXECUTABLES[name]
    return Path(get_package_prefix(package)) / 'lib' / package / exe


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@dataclass
class NodeProcess:
    """One running node: its process and the file its output goes to."""

    name: str
    process: subprocess.Popen[bytes]
    log: Path

    def output(self) -> str:
        """Everything the node wrote so far (stdout and stderr)."""
        return self.log.read_text(encoding='utf-8', errors='replace')

    def signal(self, signum: int) -> None:
        """Send ``signum`` to the node (not to its group: launch signals each process)."""
        if self.process.poll() is None:
            self.process.send_signal(signum)


@dataclass
class Plant:
    """The plant's exit summary."""

    steps: int
    total: int
    simulated: float
    wall: float
    real_time_factor: float
    rate: float
    waits: int
    lost: int
    timeouts: int
    t: float
    theta: np.ndarray = field(repr=False)


def plant_summary(text: str) -> Plant:
    """Parse the plant's exit line (`flexbeam_msgs_py.node.pacing.PaceReport.summary`)."""
    match = _PLANT.search(text)
    if match is None:
        msg = f'no plant summary in:\n{text[-2000:]}'
        raise AssertionError(msg)
    g = match.groupdict()
    return Plant(steps=int(g['steps']), total=int(g['total']), simulated=float(g['simulated']),
                 wall=float(g['wall']), real_time_factor=float(g['rtf']), rate=float(g['rate']),
                 waits=int(g['waits']), lost=int(g['lost']), timeouts=int(g['timeouts']),
                 t=float(g['t']), theta=np.array([float(v) for v in g['theta'].split(',')]))


def answered(text: str) -> tuple[int, int]:
    """(samples received, answered) from the observer's or controller's exit line."""
    match = _ANSWERS.search(text)
    if match is None:
        msg = f'no summary in:\n{text[-2000:]}'
        raise AssertionError(msg)
    return int(match['received']), int(match['answered'])


def law_answers(text: str) -> int:
    """Samples answered by eq. 51, from the controller's or observer_controller's exit line."""
    match = _LAW.search(text)
    if match is None:
        msg = f'no commands in the summary:\n{text[-2000:]}'
        raise AssertionError(msg)
    return int(match['law'])


@contextlib.contextmanager
def nodes(names: Sequence[str], overrides: Sequence[str] = (), *,
          compiled: bool = True, env: dict[str, str] | None = None,
          logs: Path | None = None) -> Iterator[dict[str, NodeProcess]]:
    """Start the named nodes with the paper params file and ``-p`` overrides; kill at exit."""
    environment = dict(os.environ if env is None else env)
    if not compiled:
        overrides = [*overrides, 'sim.kernels:=numpy']
    folder = Path(tempfile.mkdtemp(prefix='flexbeam-ros-')) if logs is None else logs
    started: dict[str, NodeProcess] = {}
    try:
        for name in names:
            log = folder / f'{name}.log'
            args = [str(executable(name)), '--ros-args', '--params-file', str(PARAMS)]
            for override in overrides:
                args += ['-p', override]
            with log.open('wb') as out:
                process = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT,
                                           env=environment, start_new_session=True,
                                           preexec_fn=_default_sigint)
            started[name] = NodeProcess(name, process, log)
        yield started
    finally:
        for node in started.values():
            if node.process.poll() is None:
                node.process.kill()
                node.process.wait()


def wait_for(node: NodeProcess, text: str, timeout: float) -> None:
    """Wait until the node's output contains ``text``."""
    end = time.monotonic() + timeout
    while text not in node.output():
        if node.process.poll() is not None or time.monotonic() > end:
            msg = f'{node.name} never said {text!r}:\n{node.output()[-2000:]}'
            raise AssertionError(msg)
        time.sleep(0.05)


def stop(started: dict[str, NodeProcess], signals: Sequence[int] = (signal.SIGINT,),
         timeout: float = 10.0) -> dict[str, int]:
    """Send each signal to every node (the second 50 ms after the first); return exit codes."""
    for k, signum in enumerate(signals):
        if k:
            time.sleep(0.05)
        for node in started.values():
            node.signal(signum)
    codes = {}
    for name, node in started.items():
        try:
            codes[name] = node.process.wait(timeout)
        except subprocess.TimeoutExpired:
            node.process.kill()
            codes[name] = node.process.wait()
    return codes

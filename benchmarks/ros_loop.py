"""The node loop on a real ROS 2: lockstep periods per wall second, paced real-time factor.

Starts the installed node executables (paper params file) over DDS, in either layout: the
plant, observer and controller (``split``) or the plant and the combined observer_controller
(``combined``);
waits for the plant's "the loop is closed", lets the loop run for ``--lockstep`` or
``--paced`` wall seconds, stops every node with SIGINT and reads their exit summaries:

* lockstep (``sim.real_time_factor:=0.0``): periods per wall second, and the largest |θ − θ of
  ``flexbeam sil``| at the same simulated time (0 to round-off: the same loop);
* paced (the default factor 1.0, ``sim.command_lag`` 1): simulated / wall time, the periods that
  waited for their command, the fraction of the plant's samples the observer answered with an
  estimate and the controller with eq. 51, and |θ − θ of ``flexbeam sil``|.

Each runs with the compiled kernels and without them (``sim.kernels:=numpy``, the numpy
path). The machine is likely shared: before each run the bare ring of
``benchmarks/ros_ring.py`` runs for ``--ring`` seconds, and each row gives its round trips per
second and the 1-minute load average next to the loop's figure, and the CPU time the loop's
processes used per period (user + system, all nodes; less dependent on the other load). Needs
a sourced ROS 2 with this repository built in a colcon workspace, a ``ROS_DOMAIN_ID`` of your
own and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. Usage::

    python benchmarks/ros_loop.py [--lockstep 10] [--paced 20] [--kernels compiled numpy]
                                  [--layouts split combined] [--ring 5]
                                  [--set sim.command_lag:=3 ...]
"""

import argparse
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1]))

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.params.schema import load_parameters
from tests.ros.node_processes import (
    LAYOUTS,
    PARAMS,
    answered,
    law_answers,
    nodes,
    plant_summary,
    stop,
    wait_for,
)

RING = Path(__file__).parent / 'ros_ring.py'


def sil_theta(overrides: list[str], t: float) -> np.ndarray:
    """θ of ``flexbeam sil`` (the embedded loop, same parameters) at simulated time t."""
    loop = ClosedLoop(load_parameters(PARAMS, overrides))
    loop.run(t)
    return loop.plant.measurement()[1]


def ring(seconds: float) -> float:
    """Round trips per wall second of the bare typed ring (``benchmarks/ros_ring.py``)."""
    process = subprocess.Popen([sys.executable, str(RING), '--seconds', str(seconds)],
                               stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, _ = process.communicate(timeout=seconds + 60.0)
    except subprocess.TimeoutExpired:
        # A ring member lost at start (seen once): stop the ring's processes, no figure.
        os.killpg(process.pid, signal.SIGTERM)
        process.wait()
        return float('nan')
    match = re.search(r'(\d+) round trips', out)
    if match is None:
        msg = f'no ring figure in {out!r}'
        raise RuntimeError(msg)
    return float(match[1])


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (``/proc/<pid>/stat``)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def measure(layout: str, overrides: list[str], wall: float,
            compiled: bool) -> dict[str, float]:
    """One run of the layout's nodes: the plant's summary and the answered fractions."""
    loop = LAYOUTS[layout]
    with nodes(loop, overrides, compiled=compiled) as started:
        wait_for(started['plant'], 'the loop is closed', 120.0)
        cpu = -sum(cpu_seconds(node.process.pid) for node in started.values())
        time.sleep(wall)
        cpu += sum(cpu_seconds(node.process.pid) for node in started.values())
        codes = stop(started)
        plant = plant_summary(started['plant'].output())
        observer = answered(started[loop[1]].output())
        controller = law_answers(started[loop[-1]].output())
    if any(codes.values()):
        msg = f'a node exited non-zero: {codes}'
        raise RuntimeError(msg)
    error = float(np.max(np.abs(plant.theta - sil_theta(overrides, plant.t))))
    return {'rate': plant.rate, 'rtf': plant.real_time_factor, 'waits': plant.waits,
            'timeouts': plant.timeouts, 'simulated': plant.simulated, 'wall': plant.wall,
            'observer': observer[1] / plant.total, 'controller': controller / plant.total,
            'error': error, 'cpu': cpu / plant.steps}


def main() -> None:
    """Run the benchmark and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--lockstep', type=float, default=10.0, help='wall s (0: skip)')
    parser.add_argument('--paced', type=float, default=20.0, help='wall s (0: skip)')
    parser.add_argument('--kernels', nargs='+', choices=('compiled', 'numpy'),
                        default=['compiled', 'numpy'])
    parser.add_argument('--layouts', nargs='+', choices=tuple(LAYOUTS),
                        default=list(LAYOUTS))
    parser.add_argument('--ring', type=float, default=5.0,
                        help='wall s of the bare ring before each run (0: skip)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME:=VALUE',
                        help='a parameter override for every node (and flexbeam sil)')
    args = parser.parse_args()
    print('kernels   layout    mode      periods/s  sim/wall  waited  no-cmd  observer  '
          'controller  |θ − sil| [rad]  CPU/period  ring/s  load')
    for kernels in args.kernels:
        for layout in args.layouts:
            for mode, wall, overrides in (('lockstep', args.lockstep,
                                           ['sim.real_time_factor:=0.0', *args.set]),
                                          ('paced', args.paced, args.set)):
                if wall <= 0:
                    continue
                floor = ring(args.ring) if args.ring > 0 else float('nan')
                r = measure(layout, overrides, wall, compiled=kernels == 'compiled')
                print(f'{kernels:9s} {layout:9s} {mode:9s} {r["rate"]:9.0f}  {r["rtf"]:8.3f}  '
                      f'{r["waits"]:6.0f}  {r["timeouts"]:6.0f}  {r["observer"]:8.2%}  '
                      f'{r["controller"]:10.2%}  {r["error"]:.2e}         '
                      f'{r["cpu"] * 1e3:6.2f} ms  {floor:6.0f}  '
                      f'{os.getloadavg()[0]:4.1f}  ({r["simulated"]:.2f} s simulated in '
                      f'{r["wall"]:.2f} s)', flush=True)


if __name__ == '__main__':
    main()

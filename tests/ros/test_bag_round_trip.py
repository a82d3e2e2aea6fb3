"""``ros2 bag`` on a real ROS 2: record the node loop, evaluate the bag, play it into an observer.

Skipped, with the reason, without rclpy (conftest) and without ``ros2 bag`` (rosbag2's ros2bag
and its MCAP plugin); the launch test runs with or without robot_state_publisher. The figures
these tests hold the code to were measured on this kind of machine (docs/ros2.md, "Recording
and evaluating with ros2 bag").
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
import contextlib
import importlib.util
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from flexbeam_bringup.eval_cli import eval_parameters, stored_parameters
from flexbeam_msgs_py import topics
from flexbeam_msgs_py.markers import BEAM_MARKERS
from flexbeam_observer.bag_series import ESTIMATE_CONTROL, read_bag
from flexbeam_observer.evaluation import Evaluation, evaluate
from tests.ros.node_processes import (
    NodeProcess,
    answered,
    nodes,
    plant_summary,
    stop,
    wait_for,
)

START = 60.0  # s of wall time the nodes may take to start (imports, numba caches)
RECORDED = [topics.absolute(t.name)
            for t in (*topics.TOPICS, topics.ESTIMATE_CONTROL, BEAM_MARKERS)]
LIKE_WITH_LIKE = 1e-9
"""|offline − online| allowed when eval starts from the online estimate: round-off."""


def _ros2() -> str:
    ros2 = shutil.which('ros2')
    if ros2 is None or importlib.util.find_spec('ros2bag') is None:
        pytest.skip('ros2 bag (rosbag2) is not available')
    return ros2


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def _ros2_process(name: str, args: Sequence[str], folder: Path) -> Iterator[NodeProcess]:
    # `ros2 <args>` in its own session with SIGINT at its default, output to a file; killed
    # at exit if still running.
    log = folder / f'{name}.log'
    with log.open('wb') as out:
        process = subprocess.Popen([_ros2(), *args], stdout=out, stderr=subprocess.STDOUT,
                                   start_new_session=True, preexec_fn=_default_sigint)
    node = NodeProcess(name, process, log)
    try:
        yield node
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def _finish(node: NodeProcess, timeout: float = 30.0) -> int:
    # SIGINT (rosbag2 closes the bag on it), then the exit code.
    node.signal(signal.SIGINT)
    return node.process.wait(timeout)


def _evaluate(bag: Path) -> Evaluation:
    contents = read_bag(bag)
    params = eval_parameters(stored_parameters(bag), None, ())
    return evaluate(contents.series, params, restarts=contents.restarts,
                    online_start=contents.online_start)


def test_sil_launch_record_gives_a_bag_ros2_bag_info_reads_and_eval_evaluates(
        tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    with _ros2_process('launch', ['launch', 'flexbeam_sim', 'sil.launch.py', 'record:=true',
                                  f'bag:={bag}'], tmp_path) as launch:
        wait_for(launch, 'the loop is closed', START)
        time.sleep(3.0)
        # A terminal's Ctrl-C: the whole group (launch, the nodes, the recorder).
        os.killpg(launch.process.pid, signal.SIGINT)
        assert launch.process.wait(60) == 0, launch.output()[-3000:]
    assert (bag / 'metadata.yaml').is_file(), launch.output()[-3000:]
    info = subprocess.run([_ros2(), 'bag', 'info', str(bag)], capture_output=True, text=True,
                          check=False, timeout=60)
    assert info.returncode == 0, info.stderr
    for topic in ('/joint_states', ESTIMATE_CONTROL, '/flexbeam/truth/beam'):
        assert topic in info.stdout
    # The parameters came with the bag, and the offline observer starts where the online one
    # was when the recorder joined: the two agree to round-off, unless the online observer
    # lost samples the recorder has (a loaded machine, paced) or the other way round, which
    # eval then says.
    assert stored_parameters(bag) is not None
    evaluation = _evaluate(bag)
    assert evaluation.started_online, evaluation.start
    assert evaluation.metrics
    if 'offline vs online' not in evaluation.start:
        assert max(evaluation.online_difference.values()) <= LIKE_WITH_LIKE, (
            evaluation.online_difference)


def test_bag_play_into_a_live_observer_reproduces_the_recorded_estimates(
        tmp_path: Path) -> None:
    _ros2()
    bag, replayed = tmp_path / 'loop', tmp_path / 'replayed'
    # Record a lockstep run from its first sample: the recorder, then the plant (it waits for
    # an observer and a controller), and those once the recorder has /joint_states. On wall
    # time: with --use-sim-time the recorder would subscribe only after the first /clock,
    # which comes with the first period.
    with _ros2_process('record', ['bag', 'record', '-s', 'mcap', '-o', str(bag), '--topics',
                                  *RECORDED], tmp_path) as recorder:
        wait_for(recorder, 'Recording...', START)
        with nodes(['plant'], ['sim.real_time_factor:=0.0', f'sim.start_timeout:={START}'],
                   logs=tmp_path) as plant:
            wait_for(recorder, "Subscribed to topic '/joint_states'", START)
            with nodes(['observer', 'controller'], ['sim.real_time_factor:=0.0'],
                       logs=tmp_path) as others:
                wait_for(plant['plant'], 'the loop is closed', START)
                time.sleep(3.0)
                assert stop({**plant, **others}) == dict.fromkeys(
                    ('plant', 'observer', 'controller'), 0)
                published = plant_summary(plant['plant'].output()).total
                online = answered(others['observer'].output())
        assert _finish(recorder) == 0
    recorded = read_bag(bag).series
    assert recorded.joints.t.size == published, 'the recorder missed samples'
    # Play /clock, /joint_states and the commands into a fresh observer, its estimates
    # recorded. Started paused and resumed once its publishers are matched: a player that
    # starts at once sends the first messages in a burst that keep-last-10 subscriptions
    # lose; and at a quarter of the loop's pace (at most 250 samples/s), which a loaded
    # machine holds (measured: docs/ros2.md).
    replay_folder = tmp_path / 'replay'
    replay_folder.mkdir()
    with nodes(['observer'], logs=replay_folder) as observer, _ros2_process(
            'record', ['bag', 'record', '-s', 'mcap', '-o', str(replayed), '--topics',
                       '/joint_states', ESTIMATE_CONTROL, '/flexbeam/estimate/joint_states'],
            replay_folder) as recorder:
        wait_for(recorder, f"Subscribed to topic '{ESTIMATE_CONTROL}'", START)
        with _ros2_process('play', ['bag', 'play', str(bag), '--start-paused', '--rate', '0.25',
                                    '--disable-keyboard-controls', '--topics', '/clock',
                                    '/joint_states', '/effort_controller/commands'],
                           replay_folder) as player:
            time.sleep(2.0)
            resume = subprocess.run([_ros2(), 'service', 'call', '/rosbag2_player/resume',
                                     'rosbag2_interfaces/srv/Resume'], capture_output=True,
                                    text=True, check=False, timeout=START)
            assert resume.returncode == 0, resume.stderr
            assert player.process.wait(120) == 0, player.output()[-3000:]
        time.sleep(1.0)
        assert stop(observer, timeout=30.0) == {'observer': 0}
        received, estimated = answered(observer['observer'].output())
        assert _finish(recorder) == 0
    # Every sample answered, none restarted the observer, and the estimates are those of
    # eval's offline observer started afresh at the bag's first sample, as the live one was
    # (float64 in and out, the same updates).
    assert received == estimated == recorded.joints.t.size
    again = read_bag(replayed).series.estimate_joints
    assert again is not None
    offline = evaluate(recorded, eval_parameters(None, None, ())).series.estimate_joints
    assert offline is not None
    np.testing.assert_array_equal(again.t, offline.t)
    np.testing.assert_allclose(again.position, offline.position, rtol=0, atol=LIKE_WITH_LIKE)
    # Against the loop's own estimates: the same when the loop's observer had the first state
    # too; a volatile topic's first message can be lost to a subscriber not yet matched, and
    # an observer that starts one sample later differs by what its start does (measured:
    # docs/ros2.md), decaying as the error equations say.
    assert recorded.estimate_joints is not None
    common, mine, theirs = np.intersect1d(again.t, recorded.estimate_joints.t,
                                          return_indices=True)
    assert common.size == recorded.estimate_joints.t.size
    difference = np.abs(again.position[mine] - recorded.estimate_joints.position[theirs])
    print(f'replayed vs recorded θ̂ over {common.size} samples: max {difference.max():.3e}, '
          f'final {difference[-1].max():.3e} rad; the loop observer received {online[0]} of '
          f'{published} states')
    if online[0] == published:
        assert difference.max() <= LIKE_WITH_LIKE

"""``Recorder.write_block`` (rows) writes the bag of the per-period typed ``write`` calls."""

from pathlib import Path

import numpy as np
import pytest

from flexbeam_bringup.recording import TRUTH_JOINT_STATES_TOPIC, Recorder
from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py import topics
from flexbeam_msgs_py.bag import cdr_rows
from flexbeam_msgs_py.errors import BagError

JOINTS = ('joint1', 'joint2', 'joint3')
POINTS = np.linspace(0.0, 1.0, 21)
STRIDE = 10


def run_arrays(first: int, periods: int) -> dict[str, np.ndarray]:
    """Stand-in loop signals of ``periods`` 1 kHz periods from period ``first`` on."""
    k = np.arange(first, first + periods)
    rng = np.random.default_rng(first)
    field = k % STRIDE == 0
    return {'t': k / 1000.0, 'theta': rng.normal(size=(periods, 3)),
            'theta_hat': rng.normal(size=(periods, 3)), 'tau': rng.normal(size=(periods, 3)),
            'field': field, 'u': rng.normal(size=(int(field.sum()), POINTS.size)),
            'loads': rng.normal(size=(int(field.sum()), 3))}


def write_per_period(recorder: Recorder, a: dict[str, np.ndarray]) -> None:
    # The message sequence of ClosedLoop._sample, period by period.
    j = 0
    for k, t in enumerate(a['t'].tolist()):
        theta, hat, tau = a['theta'][k], a['theta_hat'][k], a['tau'][k]
        recorder.write(topics.JOINT_STATES, t, cv.joint_state_msg(t, JOINTS, theta, theta,
                                                                      tau))
        recorder.write(topics.ESTIMATE_JOINT_STATES, t,
                           cv.joint_state_msg(t, JOINTS, hat, hat))
        recorder.write(topics.EFFORT_COMMAND, t, cv.effort_command_msg(tau))
        recorder.write(topics.CLOCK_TOPIC, t, cv.clock_msg(t))
        if recorder.truth_joint_states:
            recorder.write_truth_joint_state(t, theta, hat, tau)
        if a['field'][k]:
            u, (tip, moment, shear) = a['u'][j], a['loads'][j]
            for beam, tip_topic, wrench in (
                    (topics.TRUTH_BEAM, topics.TRUTH_TIP, topics.TRUTH_ROOT_WRENCH),
                    (topics.ESTIMATE_BEAM, topics.ESTIMATE_TIP, topics.ESTIMATE_ROOT_WRENCH)):
                recorder.write(beam, t, cv.beam_cloud_msg(t, POINTS, u, 2 * u))
                recorder.write(tip_topic, t, cv.tip_msg(t, 1.0, tip))
                recorder.write(wrench, t, cv.root_wrench_msg(t, moment, shear))
            j += 1


def write_as_block(recorder: Recorder, a: dict[str, np.ndarray]) -> None:
    t, tf = a['t'], a['t'][a['field']]
    u, (tip, moment, shear) = a['u'], a['loads'].T
    entries = [
        (topics.JOINT_STATES, t, cdr_rows.joint_state_rows(t, JOINTS, a['theta'], a['theta'],
                                                         a['tau'])),
        (topics.ESTIMATE_JOINT_STATES, t,
         cdr_rows.joint_state_rows(t, JOINTS, a['theta_hat'], a['theta_hat'])),
        (topics.EFFORT_COMMAND, t, cdr_rows.effort_command_rows(a['tau'])),
        (topics.CLOCK_TOPIC, t, cdr_rows.clock_rows(t)),
    ]
    if recorder.truth_joint_states:
        entries.append((TRUTH_JOINT_STATES_TOPIC, t, cdr_rows.joint_state_rows(
            t, JOINTS, a['theta'], a['theta_hat'], a['tau'])))
    for beam, tip_topic, wrench in (
            (topics.TRUTH_BEAM, topics.TRUTH_TIP, topics.TRUTH_ROOT_WRENCH),
            (topics.ESTIMATE_BEAM, topics.ESTIMATE_TIP, topics.ESTIMATE_ROOT_WRENCH)):
        entries += [(beam, tf, cdr_rows.beam_cloud_rows(tf, POINTS, u, 2 * u)),
                    (tip_topic, tf, cdr_rows.tip_rows(tf, 1.0, tip)),
                    (wrench, tf, cdr_rows.root_wrench_rows(tf, moment, shear))]
    recorder.write_block(entries)


@pytest.mark.parametrize('truth', [False, True])
def test_blocks_record_the_bag_of_the_per_period_writes(tmp_path: Path, truth: bool) -> None:
    # 1 s at 1 kHz in blocks of 100 periods, one block of 37 and one of a single period.
    sizes = [100] * 9 + [37, 1, 62]
    firsts = np.cumsum([0, *sizes[:-1]]).tolist()
    counts = {}
    for mode, write in (('single', write_per_period), ('block', write_as_block)):
        recorder = Recorder(tmp_path / mode / 'run', overwrite=False, joints=JOINTS,
                            parameters_yaml='/**:\n  ros__parameters: {}\n',
                            truth_joint_states=truth)
        for first, size in zip(firsts, sizes, strict=True):
            write(recorder, run_arrays(first, size))
        counts[mode] = recorder.counts
        recorder.close()
    assert counts['block'] == counts['single']
    assert counts['block']['/joint_states'] == 1000
    assert counts['block']['/flexbeam/truth/tip'] == 100
    assert (Recorder.TRUTH_JOINT_STATES in counts['block']) == truth
    files = [{p.name: p.read_bytes() for p in sorted((tmp_path / mode / 'run').iterdir())}
             for mode in ('single', 'block')]
    assert files[0] == files[1]


def test_truth_joint_states_need_the_truth_recorder(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / 'run', overwrite=False, joints=JOINTS,
                        parameters_yaml='/**:\n  ros__parameters: {}\n')
    t = np.array([0.0])
    with pytest.raises(BagError, match='truth_joint_states=True'):
        recorder.write_block([(TRUTH_JOINT_STATES_TOPIC, t,
                               cdr_rows.joint_state_rows(t, JOINTS, np.zeros((1, 3))))])
    recorder.close()

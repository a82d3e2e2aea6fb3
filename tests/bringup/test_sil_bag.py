"""The bag of a `flexbeam sil` run: read back with rosbags and, independently, with mcap."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from flexbeam_bringup.recording import PARAMETERS_KEY
from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.reader import BagReader

from .loop_runs import Run, run_loop

DURATION = 0.25  # [s]: 251 samples at 1 kHz, field topics every 10th


@pytest.fixture(scope='module')
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Run, Path]:
    bag = tmp_path_factory.mktemp('sil') / 'run'
    return run_loop(['controller.k3:=[0.0, 0.0, 0.0]'], DURATION, bag=bag), bag


def test_counts_per_topic(recorded: tuple[Run, Path]) -> None:
    run, bag = recorded
    samples = round(DURATION * 1000) + 1
    field = len(range(0, samples, 10))
    expected = {topics.absolute(t.name): samples if t.rate == 'full' else field
                for t in topics.TOPICS}
    reader = BagReader(bag)
    assert reader.message_counts == expected
    assert len(run.t) == samples


def test_rosbags_values_equal_the_run(recorded: tuple[Run, Path]) -> None:
    run, bag = recorded
    n = run.loop.plant_model.n_dof
    joint, commands, tips, estimates = [], [], [], []
    for topic, t_ns, msg in BagReader(bag).messages():
        if topic == '/joint_states':
            sample = conversions.joint_state_arrays(msg, ('joint1', 'joint2', 'joint3'))
            assert conversions.seconds_to_ns(sample.t) == t_ns
            joint.append((sample.position, sample.velocity, sample.effort))
        elif topic == '/effort_controller/commands':
            commands.append(conversions.effort_command_array(msg, 3))
        elif topic == '/flexbeam/truth/tip':
            tips.append(conversions.tip_values(msg).deflection)
        elif topic == '/flexbeam/estimate/joint_states':
            estimates.append(conversions.joint_state_arrays(msg, ('joint1', 'joint2',
                                                                  'joint3')).position)
    position = np.array([j[0] for j in joint])
    np.testing.assert_array_equal(position, run.x[:, :3])
    np.testing.assert_array_equal(np.array([j[1] for j in joint]), run.x[:, n:n + 3])
    # effort = the torque held over [t_k, t_{k+1}], the command of t_{k−1} (one period delay)
    np.testing.assert_array_equal(np.array([j[2] for j in joint]), run.held)
    np.testing.assert_array_equal(np.array(commands), run.command)
    np.testing.assert_array_equal(np.array(commands)[:-1], run.held[1:])
    np.testing.assert_array_equal(np.array(estimates), run.theta_hat)
    np.testing.assert_array_equal(np.array(tips), run.tip[::10])


def test_metadata_v9_and_parameters(recorded: tuple[Run, Path]) -> None:
    run, bag = recorded
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    for key in ('duration', 'starting_time', 'message_count', 'relative_file_paths', 'files',
                'compression_format', 'compression_mode', 'custom_data', 'ros_distro',
                'topics_with_message_count'):
        assert key in info, key
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        (qos,) = meta['offered_qos_profiles']
        assert qos['reliability'] == 'reliable'
        assert qos['durability'] == 'volatile'
        assert qos['depth'] == (1 if meta['name'] == '/clock' else 10)
    assert info['custom_data'][PARAMETERS_KEY] == run.params.to_ros_yaml()


def test_mcap_reads_it_independently(recorded: tuple[Run, Path]) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    run, bag = recorded
    (mcap_file,) = bag.glob('*.mcap')
    counts: dict[str, int] = {}
    positions = []
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        assert reader.get_header().profile == 'ros2'
        for channel in summary.channels.values():
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['reliability'] == 'reliable'
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/joint_states':
                positions.append(list(decoded.position))
                assert message.log_time == (decoded.header.stamp.sec * 1_000_000_000
                                            + decoded.header.stamp.nanosec)
    assert counts == BagReader(bag).message_counts
    np.testing.assert_array_equal(np.array(positions), run.x[:, :3])


def test_same_run_twice_gives_identical_payloads(recorded: tuple[Run, Path],
                                                 tmp_path: Path) -> None:
    _, bag = recorded
    again = tmp_path / 'again'
    run_loop(['controller.k3:=[0.0, 0.0, 0.0]'], DURATION, bag=again)
    first = list(BagReader(bag).raw_messages())
    second = list(BagReader(again).raw_messages())
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        assert a[0] == b[0]
        assert a[1] == b[1]
        assert bytes(a[2]) == bytes(b[2])

"""Put the rclpy test double first on ``sys.path`` and give each test a fresh fake graph.

There is no ROS 2 on the CI machines; ``rclpy_double/`` holds fake ``rclpy``,
``rcl_interfaces`` and message packages (see its ``ros_double`` module). Its message
classes are rosbags' Jazzy typestore classes, the same ones ``flexbeam_msgs_py.messages``
falls back to, so importing the double first changes no message class anywhere.
"""

from collections.abc import Iterator
from pathlib import Path
import sys

import pytest

DOUBLE = Path(__file__).parent / 'rclpy_double'
if str(DOUBLE) not in sys.path:
    sys.path.insert(0, str(DOUBLE))

from node_helpers import PAPER, ros_args  # noqa: E402
import ros_double  # noqa: E402


@pytest.fixture(autouse=True)
def ros_graph() -> Iterator[ros_double.Graph]:
    """A fresh fake ROS graph (time, topics, logs) for every test."""
    yield ros_double.reset()
    ros_double.reset()


@pytest.fixture
def start_ros() -> Iterator[object]:
    """``rclpy.init`` with the paper params file and the given overrides (shut down after)."""
    import rclpy

    def start(*overrides: str, params_file: Path = PAPER) -> None:
        rclpy.init(args=ros_args(*overrides, params_file=params_file))

    yield start
    rclpy.try_shutdown()


@pytest.fixture
def viewers() -> None:
    """A reader on every topic a node publishes (RViz, a recorder): so that they go out."""
    from flexbeam_msgs_py.markers import BEAM_MARKERS
    from flexbeam_msgs_py.topics import ESTIMATE_CONTROL, TOPICS, absolute
    from flexbeam_sim.plant_node import TRUTH_JOINT_STATES

    ros_double.listen(*(absolute(t.name) for t in (*TOPICS, ESTIMATE_CONTROL, BEAM_MARKERS,
                                                   TRUTH_JOINT_STATES)))

"""Tests on a real ROS 2 (Jazzy): skipped, with the reason, where rclpy is not importable.

CI has no ROS 2, so everything here skips there. To run them: source a ROS 2 Jazzy install
and a colcon workspace of this repository (``colcon build --symlink-install``), pick a
``ROS_DOMAIN_ID`` of your own and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, then
``pytest tests/ros``. They start the installed node executables (docs/ros2.md, "Measured on
ROS 2"); they take seconds each, not milliseconds.
"""

import importlib.util
from pathlib import Path

import pytest


def _why_not() -> str | None:
    spec = importlib.util.find_spec('rclpy')
    if spec is None or importlib.util.find_spec('ament_index_python') is None:
        return 'rclpy is not importable'
    if spec.origin is not None and 'rclpy_double' in spec.origin:
        # tests/nodes put its test double first on sys.path in this session.
        return 'rclpy is not importable (the test double shadows it: run pytest tests/ros alone)'
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the tests of this folder without a real rclpy."""
    reason = _why_not()
    if reason is None:
        return
    skip = pytest.mark.skip(reason=reason)
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.path).parents:
            item.add_marker(skip)

"""The console scripts of flexbeam_controller's ROS executables (setup.py ``entry_points``).

Each sets one BLAS thread before its node module, and numpy with it, is imported
(:func:`flexbeam_msgs_py.blas_threads.run_node`).
"""

from flexbeam_msgs_py.blas_threads import run_node


def controller(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_controller controller``; return the node's exit status."""
    return run_node('flexbeam_controller.controller_node', args)


def observer_controller(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_controller observer_controller``; return the node's exit status."""
    return run_node('flexbeam_controller.observer_controller_node', args)

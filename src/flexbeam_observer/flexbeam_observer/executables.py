"""The console scripts of flexbeam_observer's ROS executables (setup.py ``entry_points``).

Each sets one BLAS thread before its node module, and numpy with it, is imported
(:func:`flexbeam_msgs_py.blas_threads.run_node`).
"""

from flexbeam_msgs_py.blas_threads import run_node


def observer(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_observer observer``; return the node's exit status."""
    return run_node('flexbeam_observer.observer_node', args)

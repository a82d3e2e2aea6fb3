"""The console scripts of flexbeam_sim's ROS executables (setup.py ``entry_points``).

Each sets one BLAS thread before its node module, and numpy with it, is imported
(:func:`flexbeam_msgs_py.blas_threads.run_node`).
"""

from flexbeam_msgs_py.blas_threads import run_node


def plant(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_sim plant``; return the node's exit status."""
    return run_node('flexbeam_sim.plant_node', args)

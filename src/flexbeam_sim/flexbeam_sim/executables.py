"""The console scripts of flexbeam_sim's ROS executables (setup.py ``entry_points``).

Each sets one BLAS thread (:mod:`flexbeam_msgs_py.blas_threads`) before its node module, and
with it numpy, is imported; the node modules themselves change no setting when imported.
"""

from flexbeam_msgs_py.blas_threads import use_one_blas_thread


def plant(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_sim plant``: the node's ``main``; return its status."""
    use_one_blas_thread()
    # Imported only now: the node module loads numpy, whose BLAS reads the thread count.
    from flexbeam_sim.plant_node import main

    return main(args)

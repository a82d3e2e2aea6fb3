"""The console scripts of flexbeam_controller's ROS executables (setup.py ``entry_points``).

Each sets one BLAS thread (:mod:`flexbeam_msgs_py.blas_threads`) before its node module, and
with it numpy, is imported; the node modules themselves change no setting when imported.
"""

from flexbeam_msgs_py.blas_threads import use_one_blas_thread


def controller(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_controller controller``: the node's ``main``; return its status."""
    use_one_blas_thread()
    # Imported only now: the node module loads numpy, whose BLAS reads the thread count.
    from flexbeam_controller.controller_node import main

    return main(args)


def observer_controller(args: list[str] | None = None) -> int:
    """Run ``ros2 run flexbeam_controller observer_controller``; return the node's status."""
    use_one_blas_thread()
    from flexbeam_controller.observer_controller_node import main

    return main(args)

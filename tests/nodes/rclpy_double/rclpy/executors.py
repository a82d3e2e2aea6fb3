"""Test double of ``rclpy.executors``: the exception ``main()`` must catch."""


class ExternalShutdownException(Exception):
    """Context has been shutdown (raised by spin when ROS is shut down from outside)."""

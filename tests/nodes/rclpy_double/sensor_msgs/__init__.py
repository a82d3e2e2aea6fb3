"""Test double of the ``sensor_msgs`` message package."""

"""Test double of the ``visualization_msgs`` message package."""

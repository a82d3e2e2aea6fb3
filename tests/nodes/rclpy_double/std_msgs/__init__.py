"""Test double of the ``std_msgs`` message package."""

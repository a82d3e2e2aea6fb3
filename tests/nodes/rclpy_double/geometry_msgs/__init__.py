"""Test double of the ``geometry_msgs`` message package."""

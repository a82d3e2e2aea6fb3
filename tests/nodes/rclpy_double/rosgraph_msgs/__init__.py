"""Test double of the ``rosgraph_msgs`` message package."""

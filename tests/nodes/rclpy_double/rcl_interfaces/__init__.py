"""Test double of the ``rcl_interfaces`` message package."""

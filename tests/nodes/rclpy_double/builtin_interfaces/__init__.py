"""Test double of the ``builtin_interfaces`` message package."""

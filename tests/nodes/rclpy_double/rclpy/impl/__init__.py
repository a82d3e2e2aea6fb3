"""Test double of ``rclpy.impl``."""

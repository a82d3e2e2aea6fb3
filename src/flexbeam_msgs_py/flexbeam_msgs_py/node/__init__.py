"""The rclpy side of the nodes: the common node, pacing, and admission of incoming samples."""

"""Test double of ``rclpy.topic_endpoint_info``: what the nodes read of a graph endpoint."""

from __future__ import annotations


class TopicEndpointInfo:
    """A publisher or subscription in the graph: its node's name and namespace."""

    def __init__(self, *, node_name: str = '', node_namespace: str = '') -> None:
        self._node_name = node_name
        self._node_namespace = node_namespace

    @property
    def node_name(self) -> str:
        """Name of the endpoint's node."""
        return self._node_name

    @property
    def node_namespace(self) -> str:
        """Namespace of the endpoint's node."""
        return self._node_namespace

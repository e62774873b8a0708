"""Tests use the package's bounded-wait DDS client."""

from prfi_ros.nodes.ros_client import RosClient

__all__ = ["RosClient"]

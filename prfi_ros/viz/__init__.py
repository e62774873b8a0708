"""Pictures of plans and missions (matplotlib, no ROS)."""

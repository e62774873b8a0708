"""prfi_ros: plan and fly multi-hop UAV relay trajectories (PRFI) on ROS 2 Jazzy."""

__version__ = "0.1.0"

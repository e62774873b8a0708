"""Pure planning library: scenes, channels, relay rates, PRFI and baselines (no ROS)."""

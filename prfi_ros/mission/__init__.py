"""Mission library: MAVLink items, geodesy, upload protocol and mission files (no ROS)."""

"""Thin rclpy adapters over the planning and mission libraries."""

"""Thin rclpy nodes: parameters, conversions, calls into ``lightplace_ros.core``."""

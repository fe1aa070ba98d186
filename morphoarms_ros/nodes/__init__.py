"""Thin rclpy nodes around the pure cores. Importing this package needs rclpy."""

"""Command-line mains (no rclpy: the ones that need it live in nodes/)."""

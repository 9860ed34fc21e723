"""Command-line mains (thin: argument parsing and display over the library modules; no rclpy:
the ones that need it live in nodes/)."""

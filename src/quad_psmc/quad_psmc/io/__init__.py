"""Files: configuration, scenarios, bags (reading, writing, checking). No ROS."""

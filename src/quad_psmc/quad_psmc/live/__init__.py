"""The live view: a Foxglove WebSocket server that shows a run as it is published (no ROS import).

- :mod:`.cdr`: the extra messages a 3-D panel needs (tf2_msgs/TFMessage, nav_msgs/Path), as CDR
- :mod:`.view`: the server, one channel per contract topic (CDR, ``ros2msg`` schema) plus the
  body frame, the reference and flown paths, the position error and the eq. 28 input bounds
- :mod:`.layout`: the Foxglove layout shipped in ``config/foxglove/quad_psmc.json``

The nodes that feed it (``nodes/live_node.py`` beside a graph, ``play --live``) only read what
is published: nothing here is on the plant's or the controller's path.
"""

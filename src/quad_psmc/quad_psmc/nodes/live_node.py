"""Live node: serves a running graph to Foxglove (``live.view``) on a WebSocket bound to 127.0.0.1.

It subscribes to every contract topic as the recorder does, raw (the bytes, never deserialized),
but best effort: a best-effort reader is never waited for, neither by a reliable writer's history
nor by a node's end-of-run acknowledgement wait, so the plant and the controller run exactly as
without it (the lockstep run, its bag and its metrics are unchanged; tested). Transient local:
matched after the plant's first steps, it still gets what the writers hold anyway (their last 500
steps), best effort. The plant does not wait for it: it is not in ``wait_for``. It runs until it
is stopped.

    ros2 run quad_psmc live --ros-args -p port:=8765        (run_scenario.sh --live starts it)
"""
from __future__ import annotations

import sys

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_psmc.io import topics as T
from quad_psmc.io.config import quad_params
from quad_psmc.live.view import DEFAULT_PORT, LiveError, LiveView
from quad_psmc.ros import interface as ri

#: read what is published, never hold a writer back; a late match still gets the writers' history
LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class LiveNode(ri.SilNode):
    def __init__(self):
        super().__init__('live')
        d = ri.describe
        self.declare_parameter('host', '127.0.0.1', d('address the WebSocket server binds', read_only=True))
        self.declare_parameter('port', DEFAULT_PORT, d('its port (0: any free one)', 0, 65535, integer=True,
                                                       read_only=True))
        self.declare_parameter('path_every', 5, d('steps between two points of the paths', 1, 1000, integer=True,
                                                  read_only=True))
        p = quad_params()
        host, port = self.get_parameter('host').value, int(self.get_parameter('port').value)
        try:
            self.view = LiveView(host, port, bounds=(p.u_min, p.u_max),
                                 path_every=int(self.get_parameter('path_every').value))
        except LiveError as exc:
            raise ValueError(str(exc)) from None
        self.unreadable: set[str] = set()
        self.subs = [self.create_subscription(ri.message_class(msgtype), topic, self._forwarder(topic), LIVE_QOS,
                                              raw=True) for topic, msgtype in T.TOPIC_TYPES.items()]
        print(f'live: serving the run on {self.view.url} (Foxglove: open connection, Foxglove WebSocket)',
              file=sys.stderr, flush=True)

    def _forwarder(self, topic: str):
        forward = self.view.forward

        def cb(raw):
            try:
                forward(topic, raw)
            except ValueError as exc:   # a message it cannot read (another publisher's): never stop the run
                if topic not in self.unreadable:
                    self.unreadable.add(topic)
                    self.get_logger().warning(f'{topic}: not shown live: {exc}')
        return cb

    def close(self):
        self.view.close()
        print(f'live: forwarded {self.view.forwarded} messages', file=sys.stderr, flush=True)


def main(args=None):
    raise SystemExit(ri.run_node(LiveNode, 'live', args))


if __name__ == '__main__':
    main()

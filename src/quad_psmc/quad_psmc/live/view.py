"""The live view's Foxglove WebSocket server (official ``foxglove-sdk``). No ROS import: it is
handed each message's serialized bytes by whoever reads them (the live node, ``play --live``).

Every topic a run may publish (``io.topics.TOPIC_TYPES``: the contract's and a realism profile's
sensors and estimate) becomes a channel of its ROS 2 type, CDR encoded, with the type's full
``ros2msg`` definition as its schema, so Foxglove decodes it as it would a bag. Besides them,
for a 3-D panel and the plots of the shipped layout:

- ``/tf`` (tf2_msgs/TFMessage): the body frame ``base_link`` in ``world`` at every pose;
- ``/live/path/flown`` and ``/live/path/reference`` (nav_msgs/Path): the poses and the reference
  so far, one point every ``path_every`` steps, sent at most every ``path_period_s`` of wall time
  and once more on the run's end (so a client that connects late still sees the whole path);
- ``/live/position_error`` (geometry_msgs/Vector3Stamped): position minus reference at each pose;
- ``/live/cmd_bounds/lower`` and ``/upper`` (geometry_msgs/WrenchStamped): the eq. 28 bounds of
  the command, laid out as /quad/cmd is (force.z = T, torque = tau), every ``path_every`` commands.

The server advertises the Time capability and sends the simulation time of each /clock message,
so Foxglove's clock follows the run (lockstep runs faster than real time, replays at their rate).
"""
from __future__ import annotations

import threading
import time

from quad_psmc.io import topics as T
from quad_psmc.live.cdr import PathBuilder, transform
from quad_psmc.ros import wire

DEFAULT_PORT = 8765
WORLD, BODY = 'world', 'base_link'
TF = '/tf'
PATH_FLOWN = '/live/path/flown'
PATH_REFERENCE = '/live/path/reference'
POSITION_ERROR = '/live/position_error'
BOUNDS_LOWER = '/live/cmd_bounds/lower'
BOUNDS_UPPER = '/live/cmd_bounds/upper'

#: the topics the live view adds to the contract's, with their types
EXTRA_TOPICS = {
    TF: 'tf2_msgs/msg/TFMessage',
    PATH_FLOWN: 'nav_msgs/msg/Path',
    PATH_REFERENCE: 'nav_msgs/msg/Path',
    POSITION_ERROR: 'geometry_msgs/msg/Vector3Stamped',
    BOUNDS_LOWER: 'geometry_msgs/msg/WrenchStamped',
    BOUNDS_UPPER: 'geometry_msgs/msg/WrenchStamped',
}
SERVED_TOPICS = {**T.TOPIC_TYPES, **EXTRA_TOPICS}


class LiveError(RuntimeError):
    """The server cannot start (a port in use, a bad address): one line."""


def ros2msg_schema(msgtype: str) -> bytes:
    """The full ``ros2msg`` definition of ``msgtype`` (its dependencies after it), as rosbag2
    writes it into an MCAP bag."""
    return _typestore().generate_msgdef(msgtype, ros_version=2)[0].encode()


_STORE = {}


def _typestore():
    if 'store' not in _STORE:
        from rosbags.typesys import Stores, get_typestore
        _STORE['store'] = get_typestore(Stores.ROS2_JAZZY)
    return _STORE['store']


class LiveView:
    """A Foxglove WebSocket server on ``host:port`` (port 0: any free one, see :attr:`port`)
    serving the contract's topics and the extras above. ``bounds``: (lower, upper) of the command
    [T, tau_x, tau_y, tau_z], eq. 28 (``QuadParams.u_min``/``u_max``); None sends none."""

    def __init__(self, host: str = '127.0.0.1', port: int = DEFAULT_PORT, bounds=None, path_every: int = 5,
                 path_period_s: float = 0.2, name: str = 'quad_psmc'):
        import foxglove
        from foxglove.websocket import Capability, ServerListener
        if path_every < 1:
            raise LiveError(f'path_every must be at least 1, got {path_every}')
        self.subscribed = subscribed = threading.Event()     # set once a client has subscribed to a channel
        self.subscriptions = subs = set()                     # (client id, channel id) now subscribed

        class Listener(ServerListener):     # called by the SDK, on its own thread
            def on_subscribe(self, client, channel):
                subs.add((client.id, channel.id))
                subscribed.set()

            def on_unsubscribe(self, client, channel):      # also when the client disconnects
                subs.discard((client.id, channel.id))
        self.context = foxglove.Context()
        self.channels = {topic: foxglove.Channel(
            topic, message_encoding='cdr', context=self.context,
            schema=foxglove.Schema(name=msgtype, encoding='ros2msg', data=ros2msg_schema(msgtype)))
            for topic, msgtype in SERVED_TOPICS.items()}
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context,
                                                capabilities=[Capability.Time], server_listener=Listener())
        except Exception as exc:  # noqa: BLE001 - the SDK raises RuntimeError or OSError: one line either way
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise LiveError(f'cannot serve the live view on {host}:{port}: {text}') from None
        self.host = host
        self.bounds = None if bounds is None else tuple(tuple(float(v) for v in b) for b in bounds)
        self.path_every, self.path_period_s = int(path_every), float(path_period_s)
        self.flown, self.reference = PathBuilder(WORLD), PathBuilder(WORLD)
        self._steps = {T.POSE: 0, T.REF_POSE: 0, T.CMD: 0}
        self._half = {T.POSE: {}, T.REF_POSE: {}}       # stamp -> position, until the other half comes
        self._sent_at = 0.0
        self.forwarded = 0

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def forward(self, topic: str, raw, log_ns: int | None = None) -> None:
        """Send one serialized message of ``topic`` (its bytes as published) to the subscribed
        clients at ``log_ns`` (default: its header stamp), and update the extras it feeds."""
        ch = self.channels.get(topic)
        if ch is None:
            return
        data = bytes(raw)
        ns = wire.stamp_ns(data) if log_ns is None else int(log_ns)
        ch.log(data, log_time=ns)
        self.forwarded += 1
        if topic == T.CLOCK:
            self.server.broadcast_time(ns)
        elif topic in (T.POSE, T.REF_POSE):
            self._on_pose(topic, data, ns)
        elif topic == T.CMD and self.bounds is not None:
            self._on_cmd(wire.stamp_ns(data), ns)
        elif topic == T.RUN_STATUS:
            self.send_paths()

    def _on_pose(self, topic: str, data: bytes, ns: int) -> None:
        stamp, v = wire.POSE.decode(data)
        pos, quat = v[:3], v[3:]
        if topic == T.POSE:
            self.channels[TF].log(transform(stamp, WORLD, BODY, pos, quat), log_time=ns)
        path = self.flown if topic == T.POSE else self.reference
        if self._steps[topic] % self.path_every == 0:
            path.append(stamp, pos, quat if topic == T.POSE else (0.0, 0.0, 0.0, 1.0))
        self._steps[topic] += 1
        other = T.REF_POSE if topic == T.POSE else T.POSE
        twin = self._half[other].pop(stamp, None)
        if twin is None:
            self._half[topic][stamp] = pos
            if len(self._half[topic]) > 1000:        # a stamp whose other half never comes
                self._half[topic].pop(next(iter(self._half[topic])))
        else:
            p, r = (pos, twin) if topic == T.POSE else (twin, pos)
            self.channels[POSITION_ERROR].log(wire.VECTOR3.encode(stamp, [p[i] - r[i] for i in range(3)]),
                                              log_time=ns)
        if time.monotonic() - self._sent_at >= self.path_period_s:
            self.send_paths()

    def _on_cmd(self, stamp: int, ns: int) -> None:
        if self._steps[T.CMD] % self.path_every == 0:
            for topic, b in ((BOUNDS_LOWER, self.bounds[0]), (BOUNDS_UPPER, self.bounds[1])):
                self.channels[topic].log(wire.wrench(stamp, b), log_time=ns)
        self._steps[T.CMD] += 1

    def send_paths(self) -> None:
        """Send both paths as they are now (to the clients subscribed to them)."""
        self._sent_at = time.monotonic()
        for topic, path in ((PATH_FLOWN, self.flown), (PATH_REFERENCE, self.reference)):
            ch = self.channels[topic]
            if path.count and ch.has_sinks():
                ch.log(path.message(), log_time=path.last_ns)

    def wait_until_unwatched(self, stop=lambda: False, poll_s: float = 0.05) -> None:
        """Send the paths a last time, then return once no client is subscribed any more (it has
        seen everything and gone) or ``stop()`` is true."""
        self.send_paths()
        while self.subscriptions and not stop():
            time.sleep(poll_s)

    def close(self, grace_s: float = 0.2) -> None:
        """Send the paths a last time and stop the server, ``grace_s`` later (what is queued for
        the clients goes out first)."""
        try:
            self.send_paths()
            if self.subscriptions:
                time.sleep(grace_s)
        finally:
            self.server.stop()


__all__ = ['BODY', 'BOUNDS_LOWER', 'BOUNDS_UPPER', 'DEFAULT_PORT', 'EXTRA_TOPICS', 'LiveError', 'LiveView',
           'PATH_FLOWN', 'PATH_REFERENCE', 'POSITION_ERROR', 'SERVED_TOPICS', 'TF', 'WORLD', 'ros2msg_schema']

"""``ros2 run quad_psmc play BAG [--rate R] [--topics T ...] [--start S] [--delay D] [--wait-for-subscribers]
[--live [PORT]]``

Replays a bag (MCAP or sqlite3, CRCs checked: a damaged bag is refused with one line unless
``--salvage``) as ``ros2 bag play`` does: every message's serialized bytes, in log-time order,
paced by the log times (``--rate`` times as fast), each topic offered with the QoS it was
recorded with (so transient-local subscribers, like our nodes and /sil/run_status readers, match
and get their messages). ``/clock``: replayed from the bag when it has it; otherwise published
by the player at every log time (rosgraph_msgs/Clock, the contract's QoS), so a node with
``use_sim_time`` or our analyser follows the recorded flight. ``--start S`` skips the first S
seconds; ``--wait-for-subscribers`` holds the first message until every topic has a subscriber
(a recorder started beside it then gets everything). At the end the player waits until every
reliable subscriber has acknowledged what it sent (at most 10 s). ``--live [PORT]`` also serves the
replay to Foxglove on ws://127.0.0.1:PORT (default 8765; ``live.view``): it starts once a Foxglove
client has subscribed and ends once every viewer has disconnected (or on Ctrl-C).
"""
from __future__ import annotations

import argparse
import sys
import time

from rclpy.utilities import remove_ros_args
from std_msgs.msg import String

from quad_psmc.ros import interface as ri
from quad_psmc.ros import wire
from quad_psmc.io.bag_reader import BagError, read_messages
from quad_psmc.io.config import quad_params
from quad_psmc.io.topics import contract_qos
from quad_psmc.live.view import DEFAULT_PORT, LiveError, LiveView


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='play', description='replay a bag with its recorded QoS and /clock')
    ap.add_argument('bag', help='bag directory, run folder, or .mcap/.db3 file')
    ap.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    ap.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    ap.add_argument('--start', type=float, default=0.0, metavar='S', help="skip the bag's first S seconds")
    ap.add_argument('--delay', type=float, default=0.0, metavar='D', help='wait D seconds before the first message')
    ap.add_argument('--wait-for-subscribers', action='store_true',
                    help='start once every replayed topic has a subscriber (at most 30 s)')
    ap.add_argument('--wait-for-ready', metavar='ROLE', action='append', default=[],
                    help="also wait (up to 30 s) until ROLE has announced on /sil/ready that its own subscriptions "
                         "are matched (this project's recorder: 'recorder'); a publisher that sees a subscriber "
                         "does not mean that subscriber already accepts its messages (repeatable)")
    ap.add_argument('--salvage', action='store_true', help='replay the intact part of a damaged bag')
    ap.add_argument('--live', nargs='?', const=DEFAULT_PORT, type=int, metavar='PORT',
                    help=f'also serve the replay to Foxglove on ws://127.0.0.1:PORT (default {DEFAULT_PORT}); '
                         'it starts once a Foxglove client has subscribed and ends once every one has disconnected')
    args = ap.parse_args(argv)
    if args.live is not None and not 0 <= args.live <= 65535:
        ap.error(f'--live PORT must be 0..65535, got {args.live}')
    if not args.rate > 0:
        ap.error(f'--rate must be > 0, got {args.rate}')
    if args.start < 0 or args.delay < 0:
        ap.error('--start and --delay must be >= 0')
    return args


class PlayNode(ri.SilNode):
    def __init__(self, args):
        super().__init__('play')
        self.args = args
        try:
            topics, msgs, warnings = read_messages(args.bag, args.topics, salvage=args.salvage)
        except BagError as exc:
            raise ValueError(str(exc)) from None
        for w in warnings:
            self.get_logger().warning(w)
        if args.topics:
            missing = sorted(set(args.topics) - set(topics))
            if missing:
                raise ValueError(f"topic(s) {', '.join(missing)} not in the bag; it has {', '.join(sorted(topics))}")
        if not msgs:
            raise ValueError(f'{args.bag}: no message to replay')
        t0 = msgs[0][0] + int(args.start * ri.NS_PER_S)
        self.msgs = [m for m in msgs if m[0] >= t0]
        self.pubs = {name: self.create_publisher(ri.message_class(t.type), name, ri.qos_from_recorded(t.qos))
                     for name, t in topics.items()}
        self.clock = None
        if ri.CLOCK not in self.pubs:
            q = contract_qos(ri.CLOCK)
            self.clock = self.create_publisher(ri.Clock, ri.CLOCK, ri.qos_from_recorded([q]))
        self.announced: set[str] = set()
        if args.wait_for_ready:
            self.create_subscription(String, ri.READY, self._on_ready, ri.LATCHED_QOS)
        self.exit_code = 0
        self.done = False
        self.view = None
        if args.live is not None:
            p = quad_params()
            try:
                self.view = LiveView(port=args.live, bounds=(p.u_min, p.u_max))
            except LiveError as exc:
                raise ValueError(str(exc)) from None

    def _on_ready(self, m):
        info = ri.parse_ready(self, m)
        if info is not None:
            self.announced.add(info['role'])

    def _wait_for_ready(self, executor):
        t0 = time.monotonic()
        while not set(self.args.wait_for_ready) <= self.announced and time.monotonic() - t0 < 30.0:
            if ri.stop_requested():
                return
            executor.spin_once(timeout_sec=0.05)
        late = sorted(set(self.args.wait_for_ready) - self.announced)
        if late:
            self.get_logger().warning(f'no ready announcement after 30 s from {", ".join(late)}; playing anyway')

    def _wait_for_subscribers(self, executor):
        t0 = time.monotonic()
        while any(p.get_subscription_count() == 0 for p in self.pubs.values()) and time.monotonic() - t0 < 30.0:
            if ri.stop_requested():
                return
            executor.spin_once(timeout_sec=0.05)
        late = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
        if late:
            self.get_logger().warning(f'no subscriber after 30 s on {", ".join(late)}; playing anyway')

    def _wait_for_live_client(self):
        self.get_logger().info(f'serving on {self.view.url}: waiting for a Foxglove client to subscribe (Ctrl-C stops)')
        while not self.view.subscribed.wait(0.05):
            if ri.stop_requested():
                return
        time.sleep(0.5)    # the client's other subscriptions, sent with its first

    def run(self, executor):
        if self.view is not None:
            self._wait_for_live_client()
        if self.args.wait_for_subscribers:
            self._wait_for_subscribers(executor)
        if self.args.wait_for_ready:
            self._wait_for_ready(executor)
        if self.args.delay:
            time.sleep(self.args.delay)
        rate, start_log = self.args.rate, self.msgs[0][0]
        start_wall = time.monotonic()
        last_clock = None
        for log_ns, topic, raw in self.msgs:
            due = start_wall + (log_ns - start_log) / ri.NS_PER_S / rate
            while (wait := due - time.monotonic()) > 0:
                if ri.stop_requested():
                    return
                time.sleep(min(wait, 0.05))
            if self.clock is not None and log_ns != last_clock:
                self.clock.publish(ri.make_clock(log_ns))
                if self.view is not None:
                    self.view.forward(ri.CLOCK, wire.clock(log_ns), log_ns)
                last_clock = log_ns
            self.pubs[topic].publish(raw)
            if self.view is not None:
                self.view.forward(topic, raw, log_ns)
        ri.await_acks(self, 10.0)   # every reliable subscriber has what was sent (at most 10 s in all)
        wall = time.monotonic() - start_wall
        self.get_logger().info(f'played {len(self.msgs)} messages of {len(self.pubs)} topics in {wall:.2f} s')
        if self.view is not None:
            self.get_logger().info('the live view stays up until its viewers disconnect (Ctrl-C stops)')
            self.view.wait_until_unwatched(ri.stop_requested)
        self.done = True

    def close(self):
        if self.view is not None:
            self.view.close()


def main(args=None):
    argv = remove_ros_args(args if args is not None else sys.argv)[1:]
    opts = parse_args(argv)
    raise SystemExit(ri.run_node(lambda: PlayNode(opts), 'play', args))


if __name__ == '__main__':
    main()

"""Recorder node: writes every topic of the contract to a rosbag2 bag (MCAP or sqlite3) with rosbags.

Messages are taken raw (no deserialization) and written with their own header stamp, i.e.
simulation time, as the bag timestamp. The recorder tells the plant on /sil/recorder/progress
the last step it holds completely (every step topic has reached it), which bounds how far the
plant may run ahead, so a slow disk can never make the bag lose samples. The bag is split into
closed files of ``segment_s`` simulated seconds (``bag_0.mcap``, ...; see bag_writer.py), so a
recorder killed with SIGKILL loses at most the open segment. On the plant's final run status
(or SIGINT/SIGTERM) it closes the bag, readable by ``ros2 bag info``.
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from quad_psmc.ros import interface as ri
from quad_psmc.io.bag_writer import STORAGE, SegmentedBagWriter

#: Topics that carry one message per step; the progress watermark is the minimum over them.
STEP_TOPICS = (ri.POSE, ri.TWIST, ri.REF_POSE, ri.CMD, ri.ATT_REF, ri.APPLIED, ri.CTRL_STATUS)

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _msg_class(msgtype: str):
    pkg, _, name = msgtype.split('/')
    import importlib
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


class RecorderNode(Node):
    def __init__(self):
        super().__init__('recorder')
        d = ri.describe
        self.declare_parameter('output', 'bags/run/bag', d('bag directory to create', read_only=True))
        self.declare_parameter('storage', 'mcap', d('storage plugin: mcap | sqlite3', read_only=True))
        self.declare_parameter('overwrite', False, d('replace an existing bag directory', read_only=True))
        self.declare_parameter('topics', list(ri.BAG_TOPICS), d('topics to record', read_only=True))
        self.declare_parameter('require', ['all'],
                               d("topics whose publishers must be matched before announcing ready; 'all': "
                                 'every recorded topic but the run status', read_only=True))
        self.declare_parameter('progress_every', 10, d('steps between progress messages', 1, 1000, integer=True))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('segment_s', 0.5, d('simulated seconds per bag file (the most a crash can lose)',
                                                   0.1, 3600.0, read_only=True))
        g = self.get_parameter
        storage = g('storage').value
        if storage not in STORAGE:
            raise ValueError(f"'storage' must be one of {', '.join(STORAGE)}, got '{storage}'")
        topics = list(g('topics').value)
        unknown = [t for t in topics if t not in ri.BAG_TOPICS]
        if unknown:
            raise ValueError(f"'topics' has unknown topic(s) {unknown}; known: {', '.join(ri.BAG_TOPICS)}")
        self.out = Path(g('output').value)
        if self.out.exists():
            if not g('overwrite').value:
                raise ValueError(f"bag '{self.out}' already exists (set overwrite:=true to replace it)")
            shutil.rmtree(self.out)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.dt_ns = int(round(g('dt').value * ri.NS_PER_S))
        self.progress_every = int(g('progress_every').value)
        self.writer = SegmentedBagWriter(self.out, {t: ri.BAG_TOPICS[t] for t in topics}, storage,
                                         int(round(g('segment_s').value * ri.NS_PER_S)))
        self.closed = False
        self.last = {}
        self.step_topics = [t for t in STEP_TOPICS if t in topics]
        self.subs = {}
        for topic in topics:
            qos = ri.LATCHED_QOS if topic == ri.RUN_STATUS else RECORD_QOS
            self.subs[topic] = self.create_subscription(
                _msg_class(ri.BAG_TOPICS[topic]), topic, self._writer_cb(topic), qos, raw=True)
        self.pub_progress = self.create_publisher(String, ri.RECORDER_PROGRESS, ri.STEP_QOS)
        req = list(g('require').value)
        self.required = [t for t in (self.subs if req == ['all'] else req) if t in self.subs and t != ri.RUN_STATUS]
        self.reported = -1
        self.final_ns = None
        self.final_at = 0.0
        self.done = False
        self.exit_code = 0
        self._ready_pub = None
        self.timer = self.create_timer(0.02, self._check_ready)

    def _check_ready(self):
        if all(self.subs[t].get_publisher_count() > 0 for t in self.required):
            self._ready_pub = ri.announce_ready(self, 'recorder', output=str(self.out))
            self.timer.cancel()

    def _writer_cb(self, topic):
        is_step = topic in self.step_topics
        write = self.writer.write
        last = self.last

        def cb(data):
            ns = ri.raw_stamp_ns(data)
            write(topic, ns, data)
            if is_step:
                last[topic] = ns
                self._progress()
            elif topic == ri.RUN_STATUS:
                self.final_ns = ns
                self.final_at = time.monotonic()
                self._progress()
        return cb

    def _watermark(self) -> int:
        if len(self.last) < len(self.step_topics):
            return -1
        return min(self.last.values()) // self.dt_ns

    def _progress(self):
        step = self._watermark()
        # done when every step topic reached the last step, or 1 s after a run that ended on a
        # fault (the failed step's data never comes)
        finished = self.final_ns is not None and (step >= self.final_ns // self.dt_ns - 1 or not self.step_topics
                                                  or time.monotonic() - self.final_at > 1.0)
        if step - self.reported >= self.progress_every or finished:
            self.reported = step
            if step >= 0:
                self.writer.advance(step * self.dt_ns)
            self.pub_progress.publish(String(data=json.dumps({'step': step, 'finished': finished})))
        if finished and not self.done:
            self.close()
            self.done = True

    def run(self, executor):
        """Spin until the run ends; on SIGINT/SIGTERM wait a moment for the plant's last word
        (its run status says why the run ended), then close the bag."""
        while not self.done and not ri.stop_requested():
            executor.spin_once(timeout_sec=0.1)
            if self.final_ns is not None:
                self._progress()
        t0 = time.monotonic()
        while not self.done and self.final_ns is None and time.monotonic() - t0 < 2.0:
            executor.spin_once(timeout_sec=0.05)

    def close(self):
        if not self.closed:
            self.closed = True
            self.writer.close()
            summary = ', '.join(f'{t} {n}' for t, n in self.writer.counts.items())
            self.get_logger().info(f'bag closed: {self.out} ({summary})')


def main(args=None):
    raise SystemExit(ri.run_node(RecorderNode, 'recorder', args))


if __name__ == '__main__':
    main()

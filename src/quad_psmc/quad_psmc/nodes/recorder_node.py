"""Recorder node: every topic of the contract into one rosbag2 bag, as ``ros2 bag record`` does.

Messages are taken raw (``raw=True``: the serialized bytes, never deserialized) and logged at
their header stamp (simulation time), time-ordered (see bag_writer.py: one chunked, CRC-checked
MCAP per run, split only by size; ``metadata.yaml`` version 9 with each topic's offered QoS and
type hash, read from its publisher when the first message comes). The recorder tells the plant on
/sil/recorder/progress the last step whose messages are all on disk, which bounds how far the
plant may run ahead (``recorder_window``): a SIGKILL of the recorder loses at most that, plus the
open chunk (``flush_s``). A write error (a full disk) ends the recording: the reason, e.g. ``no
space left on device while writing bag_0.mcap; bag holds 0.00-2.61 s``, goes to the progress
topic, stderr and the run script's fault file, and the node exits 1 with what it could close. On
the plant's final run status (or SIGINT/SIGTERM) it closes the bag.
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from rclpy.serialization import deserialize_message
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from quad_psmc.ros import interface as ri
from quad_psmc.io.bag_writer import COMPRESSION, STORAGE, BagWriter, compression_available
from quad_psmc.io.rosbag2_meta import qos_profile
from quad_psmc.io.topics import contract_qos

#: Topics that carry one message per step; the progress watermark is the minimum over them.
STEP_TOPICS = (ri.CLOCK, ri.POSE, ri.TWIST, ri.REF_POSE, ri.CMD, ri.ATT_REF, ri.APPLIED, ri.CTRL_STATUS,
               *ri.REALISM_TOPICS)
#: Topics published ahead of the plant, only in some runs: the bag is closed once they too reached
#: the last step (if they were seen at all), since no node waits for acknowledgements after it.
LEAD_TOPICS = (ri.WIND,)

#: seconds the recorder waits for the last step's messages after the plant's run status
FINISHED_GRACE_S, FAULT_GRACE_S = 10.0, 1.0

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def offered_qos(topic: str, infos) -> list[dict]:
    """The publishers' offered QoS of ``topic`` in rosbag2's form, one profile per publisher, as
    ``ros2 bag record`` stores them. DDS discovery does not carry history and depth (rmw reports
    'unknown', 0); for the contract's topics they are filled in with what our publishers declare
    (topics.contract_qos), so that a replay offers the same depth."""
    known = contract_qos(topic)
    out = []
    for info in infos:
        q = info.qos_profile
        p = qos_profile(int(q.history), q.depth, int(q.reliability), int(q.durability), q.deadline.nanoseconds,
                        q.lifespan.nanoseconds, int(q.liveliness), q.liveliness_lease_duration.nanoseconds,
                        q.avoid_ros_namespace_conventions)
        if p['history'] == 'unknown' and (p['reliability'], p['durability']) == (known['reliability'],
                                                                               known['durability']):
            p['history'], p['depth'] = known['history'], known['depth']
        out.append(p)
    return out


class RecorderNode(ri.SilNode):
    def __init__(self):
        super().__init__('recorder')
        d = ri.describe
        self.declare_parameter('output', 'bags/run/bag', d('bag directory to create', read_only=True))
        self.declare_parameter('storage', 'mcap', d('storage plugin: mcap | sqlite3', read_only=True))
        self.declare_parameter('compression', 'none', d('MCAP chunk compression: none | zstd | lz4', read_only=True))
        self.declare_parameter('overwrite', False, d('replace an existing bag directory', read_only=True))
        self.declare_parameter('topics', list(ri.BAG_TOPICS), d('topics to record (a realism profile\'s sensors and '
                                                               'estimate too when asked for)', read_only=True))
        self.declare_parameter('require', ['all'],
                               d("topics whose publishers must be matched before announcing ready; 'all': "
                                 'every recorded topic but the run status', read_only=True))
        self.declare_parameter('progress_every', 10, d('steps between progress messages', 1, 1000, integer=True))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('flush_s', 0.2, d('simulated seconds per chunk (the most a SIGKILL loses besides the '
                                                 "plant's lead); keep below the plant's recorder_window",
                                                 0.01, 0.4, read_only=True))
        self.declare_parameter('max_bag_size', 0, d('split into a new file past this many bytes (0: never)',
                                                    0, 2**62, integer=True, read_only=True))
        param = self.get_parameter
        storage, compression = param('storage').value, param('compression').value
        if storage not in STORAGE:
            raise ValueError(f"'storage' must be one of {', '.join(STORAGE)}, got '{storage}'")
        if compression not in COMPRESSION:
            raise ValueError(f"'compression' must be one of {', '.join(COMPRESSION)}, got '{compression}'")
        if not compression_available(compression):
            raise ValueError(f"'compression' {compression} needs a Python package that is not installed")
        topics = list(param('topics').value)
        unknown = [t for t in topics if t not in ri.TOPIC_TYPES]
        if unknown:
            raise ValueError(f"'topics' has unknown topic(s) {unknown}; known: {', '.join(ri.TOPIC_TYPES)}")
        self.out = Path(param('output').value)
        if self.out.exists():
            if not param('overwrite').value:
                raise ValueError(f"bag '{self.out}' already exists (set overwrite:=true to replace it)")
            shutil.rmtree(self.out)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.dt_ns = int(round(param('dt').value * ri.NS_PER_S))
        self.progress_every = int(param('progress_every').value)
        self.expected = [t for t in topics if t != ri.RUN_STATUS]
        self.closed = False
        self.last = {}
        self.lead = {}   # the last stamp of each LEAD_TOPICS topic seen
        self.step_topics = [t for t in STEP_TOPICS if t in topics]
        self.subs = {}
        for topic in topics:
            qos = ri.LATCHED_QOS if topic == ri.RUN_STATUS else RECORD_QOS
            self.subs[topic] = self.create_subscription(
                ri.message_class(ri.TOPIC_TYPES[topic]), topic, self._writer_cb(topic), qos, raw=True)
        self.pub_progress = self.create_publisher(String, ri.RECORDER_PROGRESS, ri.STEP_QOS)
        req = list(param('require').value)
        self.required = [t for t in (self.subs if req == ['all'] else req) if t in self.subs and t != ri.RUN_STATUS]
        self.reported = -1
        self.final_ns = None
        self.final_at = 0.0
        self.final_grace = 1.0
        self.done = False
        self.failure: str | None = None
        self.exit_code = 0
        # the bag last: DDS discovery of the endpoints above runs (in its own threads) meanwhile
        self.writer = BagWriter(self.out, {t: ri.TOPIC_TYPES[t] for t in topics}, storage=storage,
                                compression=compression, expected=self.expected,
                                flush_s=float(param('flush_s').value), max_bag_size=int(param('max_bag_size').value))
        self.ready = ri.ReadyWhenMatched(self, 'recorder', [self.subs[t] for t in self.required],
                                         lambda: {'output': str(self.out)})

    def _describe_topic(self, topic: str) -> None:
        """Offered QoS and type hash of the topic's publishers (at its first message)."""
        try:
            infos = self.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 - the bag keeps the contract's profile then
            infos = []
        qos = offered_qos(topic, infos) or [qos_profile(**contract_qos(topic))]
        hashes = [str(i.topic_type_hash) for i in infos if str(getattr(i, 'topic_type_hash', '')).startswith('RIHS')]
        self.writer.add_topic(topic, ri.TOPIC_TYPES[topic], qos, hashes[0] if hashes else None)

    def _writer_cb(self, topic):
        is_step = topic in self.step_topics
        is_lead = topic in LEAD_TOPICS
        last, lead = self.last, self.lead
        seen = []

        def cb(data):
            if not seen:
                seen.append(True)
                self._describe_topic(topic)
            ns = ri.raw_stamp_ns(data)
            self.writer.write(topic, ns, data)
            if self.writer.error is not None and self.failure is None:
                self.failure = self.writer.error
            if is_step:
                last[topic] = ns
            elif is_lead:
                lead[topic] = ns
            elif topic == ri.RUN_STATUS:
                self.final_ns = ns
                self.final_at = time.monotonic()
                # a finished run's last step is on its way (the plant has it): wait as long as a
                # lockstep step may take; after a fault the failed step's data never comes
                status = deserialize_message(data, ri.DiagnosticArray).status
                finished_ok = bool(status) and status[0].message == 'finished'
                self.final_grace = FINISHED_GRACE_S if finished_ok else FAULT_GRACE_S
            # after every message, not only the step topics': the one that lets a chunk be
            # flushed may be any (a late /quad/wind backlog), and the plant may be waiting for it
            self._progress()
        return cb

    def _watermark(self) -> int:
        """The last step whose messages on every step topic have come in and are on disk."""
        if len(self.last) < len(self.step_topics):
            return -1
        received = min(self.last.values()) // self.dt_ns
        durable = self.writer.durable_ns
        return min(received, durable // self.dt_ns) if durable >= 0 else -1

    def _progress(self):
        if self.final_ns is None and self.failure is None and \
                self.writer.durable_ns // self.dt_ns - self.reported < self.progress_every:
            return   # the watermark (at most the durable step) cannot have moved far enough: most messages
        received = min(self.last.values()) // self.dt_ns if len(self.last) == len(self.step_topics) else -1
        # done when every step topic (and a lead topic seen) reached the last step, or
        # (FAULT_GRACE_S after a fault, or FINISHED_GRACE_S on a heavily loaded machine) when it will not come
        finished = False
        if self.final_ns is not None:
            last_step = self.final_ns // self.dt_ns - 1
            complete = (received >= last_step or not self.step_topics) and all(
                ns // self.dt_ns >= last_step for ns in self.lead.values())
            finished = complete or time.monotonic() - self.final_at > self.final_grace
        if finished and not self.done:
            self.close()          # the bag is closed before the plant hears it is finished
            self.done = True
        step = self._watermark() if not finished else received
        if step - self.reported >= self.progress_every or finished or self.failure:
            self.reported = step
            info = {'step': step, 'finished': finished}
            if self.failure:
                info['error'] = self.failure
            self.pub_progress.publish(String(data=json.dumps(info)))

    def run(self, executor):
        """Spin until the run ends; on SIGINT/SIGTERM wait a moment for the plant's last word
        (its run status says why the run ended), then close the bag."""
        checked = 0.0
        while not self.done and not ri.stop_requested() and self.failure is None:
            executor.spin_once(timeout_sec=0.1)
            if self.final_ns is not None:
                self._progress()
            # only published topics hold the bag's order back; not before the recorder is ready
            # (its required inputs matched): a topic dropped from the set while its publisher was
            # still being discovered had its first samples logged late (seen with /quad/wind)
            if self.ready.publisher is not None and time.monotonic() - checked > 0.5:
                checked = time.monotonic()
                self.writer.set_expected([t for t in self.expected if self.subs[t].get_publisher_count() > 0])
        t0 = time.monotonic()
        while not self.done and self.final_ns is None and self.failure is None and time.monotonic() - t0 < 2.0:
            executor.spin_once(timeout_sec=0.05)
        if self.failure is not None:
            self.close()
            self._progress()
            raise ri.FatalNodeError(self.failure)

    def close(self):
        if not self.closed:
            self.closed = True
            self.writer.close()
            if self.writer.error is not None:
                self.failure = self.failure or self.writer.error
                return
            summary = ', '.join(f'{t} {n}' for t, n in self.writer.counts.items())
            late = f'; {self.writer.late} late messages logged at the current time' if self.writer.late else ''
            self.get_logger().info(f'bag closed: {self.out} ({summary}){late}')


def main(args=None):
    raise SystemExit(ri.run_node(RecorderNode, 'recorder', args))


if __name__ == '__main__':
    main()

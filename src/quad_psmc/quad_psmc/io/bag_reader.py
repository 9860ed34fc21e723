"""Reading a run's bag (MCAP or sqlite3, ours or a real ``ros2 bag record``) into aligned arrays.

No ROS install needed. MCAP files are walked by :mod:`quad_psmc.io.mcap_scan`, which checks every
CRC (chunks, data section, summary); sqlite3 bags are read with ``rosbags``. The contract's
fixed-layout messages (PoseStamped, TwistStamped, WrenchStamped, Vector3Stamped, DiagnosticArray)
are parsed straight from their CDR bytes with ``struct`` (about 20 times faster than a generic
deserialisation); anything else, or a message whose bytes do not fit the layout, goes through
``rosbags`` deserialisation. Damage is a one-line BagError naming the file, what is wrong and
the time range it costs; with ``salvage=True`` the intact part is read and the damage becomes a
warning (``RunData.warnings``, ``RunData.damage``).

A bag may be given as its directory (with ``metadata.yaml``), as the directory of a run whose
recorder never wrote ``metadata.yaml`` (its ``.mcap`` files, or its single ``.db3``, are read), or
as the storage file itself. An MCAP file without a footer is a damaged file when ``metadata.yaml``
says the bag was closed, and an unclosed one (its recorder was killed) when there is no
``metadata.yaml``: its intact chunks are read with a warning; ``bag-recover`` closes it.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_psmc.io import mcap_scan
from quad_psmc.io.cdr import CdrError, parse_diagnostic_array, parse_odometry, parse_stamped, parse_stamped_many
from quad_psmc.io import topics as T
from quad_psmc.io.bag_damage import diagnose, diagnose_metadata
from quad_psmc.io.bag_files import (MCAP_MAGIC, BagError, closed_expected, is_mcap, resolve,  # noqa: F401
                                     storage_files)
from quad_psmc.io.rosbag2_meta import normalize_qos, parse_qos_yaml



@dataclass
class Series:
    t_ns: np.ndarray
    values: np.ndarray


@dataclass
class RunData:
    path: Path
    series: dict = field(default_factory=dict)     # topic -> Series
    ctrl_status: list = field(default_factory=list)  # (t_ns, level, message, values dict)
    run_status: dict | None = None
    counts: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)      # every topic in the bag -> message type
    fast_path: dict = field(default_factory=dict)  # topic -> messages parsed from raw CDR
    warnings: list = field(default_factory=list)   # one line each: unclosed files, salvaged damage
    damage: list = field(default_factory=list)     # salvaged damage: {file, what, offset, t0_s, t1_s}

    def has(self, topic: str) -> bool:
        return topic in self.series and len(self.series[topic].t_ns) > 0


# --- generic extraction (deserialised messages) ---------------------------------------------------
def _stamp(h) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def _pose(m):
    p, q = m.pose.position, m.pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _twist(m):
    lin, ang = m.twist.linear, m.twist.angular
    return (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


def _wrench(m):
    w = m.wrench
    return (w.force.z, w.torque.x, w.torque.y, w.torque.z)


def _vec3(m):
    return (m.vector.x, m.vector.y, m.vector.z)


def _odom(m):
    p, q = m.pose.pose.position, m.pose.pose.orientation
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w, *m.pose.covariance, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z,
            *m.twist.covariance)


#: topic -> (expected type, extractor of a deserialised message, number of doubles after the
#: header in the raw layout, indices of the wanted doubles)
_LAYOUT = {
    'geometry_msgs/msg/PoseStamped': (_pose, 7, None),
    'geometry_msgs/msg/TwistStamped': (_twist, 6, None),
    'geometry_msgs/msg/WrenchStamped': (_wrench, 6, (2, 3, 4, 5)),
    'geometry_msgs/msg/Vector3Stamped': (_vec3, 3, None),
}
EXTRACT = {T.POSE: _pose, T.REF_POSE: _pose, T.TWIST: _twist, T.WIND: _twist, T.CMD: _wrench, T.APPLIED: _wrench,
           T.ATT_REF: _vec3, T.SENSOR_POSE: _pose, T.SENSOR_TWIST: _twist, T.ODOM: _odom}
STATUS_TOPICS = (T.CTRL_STATUS, T.RUN_STATUS)
POSE_TOPICS = (T.POSE, T.REF_POSE, T.SENSOR_POSE)
ODOM_TYPE = 'nav_msgs/msg/Odometry'


def odometry_rows(v: np.ndarray) -> np.ndarray:
    """Odometry doubles (n x 85) as analysed rows (n x 84): position, Euler angles, the pose
    covariance (36), world velocity, body rates, the twist covariance (36)."""
    v = np.asarray(v, dtype=float).reshape(-1, 85)
    return np.concatenate([v[:, :3], quaternions_to_euler(v[:, 3:7]), v[:, 7:]], axis=1)


def _diag_generic(msg):
    return _stamp(msg.header), [(int(st.level), st.name, st.message, st.hardware_id,
                                 {kv.key: kv.value for kv in st.values}) for st in msg.status]


def quaternions_to_euler(q: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions ``(x, y, z, w)`` -> (n, 3) ZYX Euler angles (vectorised
    :func:`quad_psmc.core.model.euler_from_quaternion`)."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([phi, theta, psi], axis=1)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    kind = 'struct.error' if isinstance(exc, struct.error) else type(exc).__name__
    return f'{kind}: {text.splitlines()[0]}' if text else kind


# --- reading ------------------------------------------------------------------------------------
def read_run(path, topics=None, salvage: bool = False) -> RunData:
    """Every contract topic of the bag at ``path`` (or only ``topics``) as time-sorted arrays.

    Values: pose topics (x, y, z, phi, theta, psi); twist topics (vx, vy, vz, p, q, r); wrench
    topics (T, tau_x, tau_y, tau_z); attitude_ref (phi_d, theta_d, psi_d); odometry
    (``odometry_rows``: pose, its covariance, twist, its covariance). Stamps are the
    messages' header stamps (simulation time). Damage raises BagError unless ``salvage``."""
    path = Path(path)
    target = resolve(path)
    data = RunData(path)
    wanted = set(EXTRACT) | set(STATUS_TOPICS)
    if topics is not None:
        wanted &= set(topics)
    files = storage_files(target)
    if files and all(is_mcap(f) for f in files):
        damage = diagnose_metadata(target)
        if damage:
            raise BagError(f'{damage[0]}: unreadable bag: {damage[1]}')
        _read_mcap(files, data, wanted, salvage, closed_expected(target))
    else:
        _read_rosbags(target, data, wanted)
    return data


def _read_mcap(files, data: RunData, wanted, salvage: bool, closed_expected: bool) -> None:
    groups: dict[str, list] = {}
    for i, f in enumerate(files):
        try:
            s = mcap_scan.scan(f, want=wanted.__contains__)
        except mcap_scan.McapError as exc:
            raise BagError(f'{f}: unreadable bag: {exc}') from None
        for cid, ch in s.channels.items():
            data.types.setdefault(ch.topic, s.type_of(cid))
        _mcap_problems(f, s, data, salvage, closed_expected or i < len(files) - 1)
        for cid, raws in s.collected.items():
            if raws:
                groups.setdefault(s.topic_of(cid), []).append((s.type_of(cid), raws))
    store = []

    def deserialize(raw, msgtype):
        if not store:
            from rosbags.typesys import Stores, get_typestore
            store.append(get_typestore(Stores.ROS2_JAZZY))
        return store[0].deserialize_cdr(bytes(raw), msgtype)
    for topic, gs in groups.items():
        data.counts[topic] = sum(len(raws) for _, raws in gs)
        _parse_topic(deserialize, topic, gs, data)


def _mcap_problems(f: Path, s, data: RunData, salvage: bool, must_be_closed: bool) -> None:
    held = mcap_scan.fmt_range(s.start_ns, s.end_ns) if s.start_ns is not None else 'no message'
    if not s.closed:
        if must_be_closed and not salvage:
            raise BagError(f'{f}: unreadable bag: {s.truncated}; `bag-recover` closes it, --salvage reads its '
                           f'intact chunks ({held})')
        if must_be_closed:
            data.warnings.append(f'{f}: {s.truncated}; read its intact chunks only ({held})')
        else:
            data.warnings.append(f'{f}: unclosed (its recorder stopped without closing it): read {held} from its '
                                 f'intact chunks; `ros2 run quad_psmc bag-recover {f.parent}` closes it')
    for d in s.damage:
        if not salvage:
            raise BagError(f'{f}: unreadable bag: {mcap_scan.describe(d)} (--salvage analyses the intact part)')
        data.warnings.append(f'{f}: {mcap_scan.describe(d)}; analysing the intact part')
        data.damage.append({'file': str(f), 'what': d.what, 'offset': d.offset, 'lost': d.lost,
                            't0_s': None if d.start_ns is None else d.start_ns / 1e9,
                            't1_s': None if d.end_ns is None else d.end_ns / 1e9})


def _read_rosbags(target: Path, data: RunData, wanted) -> None:
    from rosbags.highlevel import AnyReader
    raws: dict[str, list] = {}
    try:
        with AnyReader([target]) as reader:
            data.types = {c.topic: c.msgtype for c in reader.connections}
            conns = [c for c in reader.connections if c.topic in wanted]
            for conn, _, raw in reader.messages(connections=conns):
                raws.setdefault(conn.topic, {}).setdefault(conn.msgtype, []).append(raw)
            for topic, by_type in raws.items():
                data.counts[topic] = sum(len(v) for v in by_type.values())
                _parse_topic(reader.deserialize, topic, list(by_type.items()), data)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many kinds (incl. bare OverflowError) on damage
        damage = None
        try:
            damage = diagnose(target)
        except Exception:  # noqa: BLE001 - the diagnosis must never hide the error
            damage = None
        if damage:
            raise BagError(f'{damage[0]}: unreadable bag: {damage[1]}') from None
        files = storage_files(target) if target.exists() else []
        name = files[0] if len(files) == 1 else target
        raise BagError(f'{name}: unreadable bag: corrupt or unsupported content ({_one_line(exc)})') from None


def _parse_topic(deserialize, topic, groups, data: RunData):
    """``groups``: [(msgtype, [raw, ...])] of one topic."""
    if topic in STATUS_TOPICS:
        entries = []
        fast = 0
        for msgtype, raws in groups:
            for raw in raws:
                try:
                    if msgtype != 'diagnostic_msgs/msg/DiagnosticArray':
                        raise CdrError('type')
                    ns, statuses = parse_diagnostic_array(raw)
                    fast += 1
                except (CdrError, struct.error, IndexError):
                    ns, statuses = _diag_generic(deserialize(raw, msgtype))
                for level, _name, message, _hw, values in statuses:
                    entries.append((ns, level, message, values))
        data.fast_path[topic] = fast
        entries.sort(key=lambda e: e[0])
        if topic == T.CTRL_STATUS:
            data.ctrl_status = entries
        elif entries:
            e = entries[-1]
            data.run_status = {'t_ns': e[0], 'level': e[1], 'message': e[2], 'values': e[3]}
        return
    ts, vs = [], []
    fast = 0
    extract = EXTRACT[topic]
    for msgtype, raws in groups:
        layout = _LAYOUT.get(msgtype)
        n_doubles = layout[1] if layout is not None and extract is layout[0] else None
        pick = layout[2] if n_doubles else None
        many = parse_stamped_many(raws, n_doubles) if n_doubles else None
        if many is not None:     # every message of the group in one array read: the same numbers
            ns, vals = many
            ts.append(ns)
            vs.append(vals[:, list(pick)] if pick is not None else vals)
            fast += len(raws)
            continue
        gts, gvs, n_fast = _parse_each(raws, msgtype, deserialize, extract, n_doubles, pick)
        fast += n_fast
        ts.append(np.asarray(gts, dtype=np.int64))
        vs.append(np.asarray(gvs, dtype=float).reshape(len(gts), -1))
    data.fast_path[topic] = fast
    t = np.concatenate(ts)
    v = np.concatenate(vs)
    if topic in POSE_TOPICS:
        v = np.concatenate([v[:, :3], quaternions_to_euler(v[:, 3:7])], axis=1) if len(v) else np.zeros((0, 6))
    elif topic == T.ODOM:
        v = odometry_rows(v) if len(v) else np.zeros((0, 84))
    order = np.argsort(t, kind='stable')
    data.series[topic] = Series(t[order], v[order])


def _parse_each(raws, msgtype, deserialize, extract, n_doubles, pick):
    """(stamps, values, how many took the fast path) of one group's messages, one by one."""
    ts, vs = [], []
    fast = 0
    odom = msgtype == ODOM_TYPE and extract is _odom
    for raw in raws:
        try:
            if odom:
                ns, vals = parse_odometry(raw)
            elif n_doubles is None:
                raise CdrError('type')
            else:
                ns, vals = parse_stamped(raw, n_doubles)
            if pick is not None:
                vals = tuple(vals[i] for i in pick)
            fast += 1
        except (CdrError, struct.error):
            msg = deserialize(raw, msgtype)
            ns, vals = _stamp(msg.header), extract(msg)
        ts.append(ns)
        vs.append(vals)
    return ts, vs, fast


# --- every message, in log-time order (replay) ------------------------------------------------------
@dataclass
class BagTopic:
    name: str
    type: str
    qos: list                      # offered QoS profiles as recorded (rosbag2 version-9 dicts)
    count: int = 0


def read_messages(path, topics=None, salvage: bool = False) -> tuple[dict, list, list]:
    """({topic: BagTopic}, [(log_ns, topic, raw bytes)] in log-time order, warnings) of every
    message of the bag at ``path`` (or only those of ``topics``), CRCs checked as by read_run."""
    target = resolve(Path(path))
    files = storage_files(target)
    keep = None if topics is None else set(topics)
    if not (files and all(is_mcap(f) for f in files)):
        return _messages_rosbags(target, keep)
    damage = diagnose_metadata(target)
    if damage:
        raise BagError(f'{damage[0]}: unreadable bag: {damage[1]}')
    info: dict[str, BagTopic] = {}
    out: list = []
    data = RunData(Path(path))
    for i, f in enumerate(files):
        try:
            s = mcap_scan.scan(f, want=lambda topic: False, ordered=True)
        except mcap_scan.McapError as exc:
            raise BagError(f'{f}: unreadable bag: {exc}') from None
        _mcap_problems(f, s, data, salvage, closed_expected(target) or i < len(files) - 1)
        names = {}
        for cid, ch in s.channels.items():
            if keep is None or ch.topic in keep:
                names[cid] = ch.topic
                qos = parse_qos_yaml((ch.metadata or {}).get('offered_qos_profiles', ''))
                info.setdefault(ch.topic, BagTopic(ch.topic, s.type_of(cid), qos))
        for log_ns, cid, raw in s.ordered:
            topic = names.get(cid)
            if topic is not None:
                out.append((log_ns, topic, bytes(raw)))
                info[topic].count += 1
    out.sort(key=lambda m: m[0])   # stable: file order within one log time
    return info, out, data.warnings


def _messages_rosbags(target: Path, keep) -> tuple[dict, list, list]:
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2.metadata import dump_qos_v9
    info, out = {}, []
    try:
        with AnyReader([target]) as reader:
            conns = [c for c in reader.connections if keep is None or c.topic in keep]
            for c in conns:
                qos = [normalize_qos(q) for q in dump_qos_v9(getattr(c.ext, 'offered_qos_profiles', []) or [])]
                info.setdefault(c.topic, BagTopic(c.topic, c.msgtype, qos))
            for conn, log_ns, raw in reader.messages(connections=conns):
                out.append((log_ns, conn.topic, bytes(raw)))
                info[conn.topic].count += 1
    except Exception as exc:  # noqa: BLE001 - one line naming the bag, as read_run
        damage = diagnose(target)
        if damage:
            raise BagError(f'{damage[0]}: unreadable bag: {damage[1]}') from None
        raise BagError(f'{target}: unreadable bag: corrupt or unsupported content ({_one_line(exc)})') from None
    out.sort(key=lambda m: m[0])
    return info, out, []


# --- progress of a bag being written -------------------------------------------------------------
class McapProgress:
    """The stamp of the last message in a *growing* MCAP file, from its complete chunk records
    (op 0x06: message_start_time, message_end_time). Polls resume where the last one stopped."""

    def __init__(self, path):
        self.path = Path(path)
        self.offset = 0
        self.last_ns: int | None = None

    def poll(self) -> int | None:
        try:
            size = self.path.stat().st_size
            with self.path.open('rb') as f:
                if self.offset == 0:
                    if f.read(8) != MCAP_MAGIC:
                        return self.last_ns
                    self.offset = 8
                f.seek(self.offset)
                while self.offset + 9 <= size:
                    hdr = f.read(9)
                    if len(hdr) < 9:
                        break
                    op, length = hdr[0], int.from_bytes(hdr[1:], 'little')
                    end = self.offset + 9 + length
                    if end > size:
                        break   # record still being written
                    if op == 0x06 and length >= 16:
                        _, stop = struct.unpack('<QQ', f.read(16))
                        self.last_ns = stop if self.last_ns is None else max(self.last_ns, stop)
                    elif op in (0x02, 0x0F):   # footer / data end
                        self.offset = end
                        break
                    f.seek(end)
                    self.offset = end
        except OSError:
            pass
        return self.last_ns


__all__ = ['BagError', 'BagTopic', 'McapProgress', 'RunData', 'Series', 'odometry_rows', 'quaternions_to_euler',
           'read_messages', 'read_run']

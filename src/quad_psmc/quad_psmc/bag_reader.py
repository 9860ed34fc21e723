"""Reading a run's bag (MCAP or sqlite3, ours or a real ``ros2 bag record``) into aligned arrays.

Uses ``rosbags`` only (no ROS install needed). Any damage is reported as a one-line BagError.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import topics as T
from .model import euler_from_quaternion


class BagError(RuntimeError):
    pass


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

    def has(self, topic: str) -> bool:
        return topic in self.series and len(self.series[topic].t_ns) > 0


def _stamp(h) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def _pose(m):
    p, q = m.pose.position, m.pose.orientation
    return (p.x, p.y, p.z, *euler_from_quaternion(q.x, q.y, q.z, q.w))


def _twist(m):
    lin, ang = m.twist.linear, m.twist.angular
    return (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


def _wrench(m):
    w = m.wrench
    return (w.force.z, w.torque.x, w.torque.y, w.torque.z)


def _vec3(m):
    return (m.vector.x, m.vector.y, m.vector.z)


EXTRACT = {T.POSE: _pose, T.REF_POSE: _pose, T.TWIST: _twist, T.WIND: _twist, T.CMD: _wrench, T.APPLIED: _wrench,
           T.ATT_REF: _vec3}


def read_run(path) -> RunData:
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    data = RunData(path)
    buf: dict[str, tuple[list, list]] = {}
    try:
        with AnyReader([path]) as reader:
            conns = [c for c in reader.connections if c.topic in EXTRACT or c.topic in (T.CTRL_STATUS, T.RUN_STATUS)]
            for conn, _, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                topic = conn.topic
                data.counts[topic] = data.counts.get(topic, 0) + 1
                if topic in EXTRACT:
                    ts, vs = buf.setdefault(topic, ([], []))
                    ts.append(_stamp(msg.header))
                    vs.append(EXTRACT[topic](msg))
                else:
                    for st in msg.status:
                        entry = (_stamp(msg.header), int(st.level), st.message, {kv.key: kv.value for kv in st.values})
                        if topic == T.CTRL_STATUS:
                            data.ctrl_status.append(entry)
                        else:
                            data.run_status = {'t_ns': entry[0], 'level': entry[1], 'message': entry[2],
                                               'values': entry[3]}
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many kinds (incl. bare OverflowError) on damage
        kind = type(exc).__name__
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else 'no detail'
        raise BagError(f'{path}: unreadable bag ({kind}: {text})') from None
    for topic, (ts, vs) in buf.items():
        t = np.asarray(ts, dtype=np.int64)
        v = np.asarray(vs, dtype=float)
        order = np.argsort(t, kind='stable')
        data.series[topic] = Series(t[order], v[order])
    return data


def align(data: RunData, topics, window=None):
    """Steps present in every topic of ``topics`` (intersection of stamps), inside ``window``
    (t0, t1) seconds if given. Returns (t_ns, {topic: values aligned})."""
    common = None
    for topic in topics:
        t = data.series[topic].t_ns
        common = t if common is None else np.intersect1d(common, t, assume_unique=False)
    common = np.unique(common) if common is not None else np.zeros(0, np.int64)
    if window is not None:
        t0, t1 = window
        sec = common / 1e9
        common = common[(sec >= t0 - 1e-12) & (sec <= t1 + 1e-12)]
    out = {}
    for topic in topics:
        s = data.series[topic]
        _, first = np.unique(s.t_ns, return_index=True)
        t_u, v_u = s.t_ns[first], s.values[first]
        idx = np.searchsorted(t_u, common)
        out[topic] = v_u[idx]
    return common, out


def status_series(data: RunData, key: str, window=None) -> np.ndarray:
    vals = []
    for t_ns, _, _, values in data.ctrl_status:
        if key in values and (window is None or window[0] - 1e-12 <= t_ns / 1e9 <= window[1] + 1e-12):
            try:
                vals.append(float(values[key]))
            except ValueError:
                vals.append(math.nan)
    return np.asarray(vals, dtype=float)

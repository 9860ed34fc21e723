"""One run as one typed record, built in one place whether it was flown in the ROS graph (read
from its bag) or in process (laid out as its bag would hold it): identity, scenario, every
per-step series aligned once on one time axis, the controller's status, the plant's last word.
The metrics (``analysis.analyze.metrics_from_record``), ``metrics.json``, the campaign rows and
the claims are all computed from it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_psmc.core.model import quaternion_from_euler
from quad_psmc.core.step import status_values
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind
from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import RunData, Series, odometry_rows, quaternions_to_euler, read_run
from quad_psmc.io.run_folder import run_metadata, run_scenario
from quad_psmc.io.scenario import WIND_COUPLING_KEYS

_TOL_S = 1e-12


def _in(t_ns: np.ndarray, window) -> np.ndarray:
    if window is None:
        return np.ones(len(t_ns), dtype=bool)
    sec = t_ns / 1e9
    return (sec >= window[0] - _TOL_S) & (sec <= window[1] + _TOL_S)


def expand_status(entries: list) -> list:
    """Controller status entries with every compact one (message CTRL_STATUS_UNCHANGED: only the
    per-step keys) completed from the last full status before it: its other keys and message."""
    if not any(e[2] == T.CTRL_STATUS_UNCHANGED for e in entries):
        return list(entries)
    out, full = [], None
    for ns, level, message, values in entries:
        if message == T.CTRL_STATUS_UNCHANGED and full is not None:
            out.append((ns, level, full[2], {**full[3], **values}))
        else:
            out.append((ns, level, message, values))
            if message != T.CTRL_STATUS_UNCHANGED:
                full = (ns, level, message, values)
    return out


class RunArrays:
    """Every per-step series of a run on one time axis (the union of every message's stamp),
    aligned once. A topic's values are NaN, and ``present`` False, at stamps it has no message
    for (a stamp's first message counts, as a bag reader would take it). The controller status
    keeps its own entries (one per step), with one column of strings per key."""

    def __init__(self, t_ns: np.ndarray, values: dict, present: dict, status: list):
        self.t_ns, self.values, self.present = t_ns, values, present
        self.status_t = np.array([e[0] for e in status], dtype=np.int64)
        self.status_entries = status
        self._columns: dict[str, tuple[np.ndarray, list]] = {}

    @classmethod
    def from_data(cls, data: RunData) -> RunArrays:
        status = expand_status(data.ctrl_status)
        stamps = [s.t_ns for s in data.series.values()]
        t = np.unique(np.concatenate(stamps)).astype(np.int64) if stamps else np.zeros(0, np.int64)
        values, present = {}, {}
        for topic, s in data.series.items():
            _, first = np.unique(s.t_ns, return_index=True)
            idx = np.searchsorted(t, s.t_ns[first])
            v = np.full((len(t),) + s.values.shape[1:], np.nan)
            v[idx] = s.values[first]
            p = np.zeros(len(t), dtype=bool)
            p[idx] = True
            values[topic], present[topic] = v, p
        return cls(t, values, present, status)

    def has(self, topic: str) -> bool:
        return topic in self.present and bool(self.present[topic].any())

    def steps(self, topics, window=None) -> tuple[np.ndarray, dict]:
        """The stamps where every topic of ``topics`` has a message, inside ``window`` (t0, t1) s,
        and each topic's values there."""
        keep = _in(self.t_ns, window)
        for topic in topics:
            keep &= self.present[topic]
        return self.t_ns[keep], {topic: self.values[topic][keep] for topic in topics}

    def _column(self, key: str) -> tuple[np.ndarray, list]:
        if key not in self._columns:
            rows = [(e[0], e[3][key]) for e in self.status_entries if key in e[3]]
            self._columns[key] = (np.array([r[0] for r in rows], dtype=np.int64), [r[1] for r in rows])
        return self._columns[key]

    def status_strings(self, key: str, window=None) -> list[str]:
        """The status key's value at every step that carries it, inside ``window``."""
        t, vals = self._column(key)
        keep = _in(t, window)
        return [v for v, k in zip(vals, keep) if k]

    def status_series(self, key: str, window=None) -> np.ndarray:
        """The status key as numbers (NaN where a value is not one), inside ``window``."""
        out = []
        for v in self.status_strings(key, window):
            try:
                out.append(float(v))
            except ValueError:
                out.append(math.nan)
        return np.asarray(out, dtype=float)


@dataclass
class RunRecord:
    """One run.

    ``meta``: what is known of the run (scenario, mode, seed, gain set, saturate; from the run
    folder, the campaign task or the bag). ``arrays``: its series (:class:`RunArrays`).
    ``run_status``: the plant's last word (message and values), or None. ``source``: the bag or
    ``in-process``. ``warnings``, ``damage``: what reading the bag found.
    """

    meta: dict
    arrays: RunArrays
    scenario: dict | None = None
    run_status: dict | None = None
    source: str = ''
    warnings: list = field(default_factory=list)
    damage: list = field(default_factory=list)

    @classmethod
    def from_data(cls, data: RunData, meta: dict | None = None, scenario: dict | None = None) -> RunRecord:
        return cls(dict(meta or {}), RunArrays.from_data(data), scenario, data.run_status, str(data.path),
                   list(data.warnings), list(data.damage))

    @classmethod
    def from_bag(cls, bag, salvage: bool = False) -> tuple[RunRecord, RunData]:
        """A bag's record (and the data it was read from), its run folder's metadata and scenario."""
        data = read_run(Path(bag), salvage=salvage)
        return cls.from_data(data, run_metadata(Path(bag)), run_scenario(Path(bag))), data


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


def status_strings(data: RunData, key: str, window=None) -> list[str]:
    return [values[key] for t_ns, _, _, values in data.ctrl_status
            if key in values and (window is None or window[0] - 1e-12 <= t_ns / 1e9 <= window[1] + 1e-12)]


# --- an in-process run, laid out as its bag would hold it ------------------------------------------
def diag_str(v) -> str:
    """A value as the nodes put it into a DiagnosticStatus."""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def pose_series(ns, pos, euler) -> Series:
    """What a PoseStamped gives back: position and the Euler angles of its quaternion."""
    q = np.array([quaternion_from_euler(*(float(a) for a in e)) for e in euler]).reshape(-1, 4)
    return Series(ns, np.column_stack([pos, quaternions_to_euler(q)]) if len(ns) else np.zeros((0, 6)))


def ctrl_status(ns, mode: str, sim) -> list:
    """The /quad/controller/status entries the controller node publishes for these steps (the
    loop's ``sim.status``: each step's level, message and info, as ``core.step.ControlStep``
    gave them)."""
    out = []
    holds, rescues = np.cumsum(sim.safe_hold), np.cumsum(sim.rescued)
    for k, (t, (level, message, info)) in enumerate(zip(ns, sim.status)):
        values = {'mode': mode, 'compute_time_ms': float(sim.compute_s[k]) * 1e3, 'safe_holds': int(holds[k]),
                  'rescues': int(rescues[k])}
        values.update(status_values(info))
        out.append((int(t), level, message or mode, {key: diag_str(v) for key, v in values.items()}))
    return out


def wind_samples(scenario: dict, n: int) -> np.ndarray:
    """The gust samples of the first ``n`` steps (the wind node's sequence: same model, seed, dt;
    or the samples of the bag a ``from_bag`` wind replays)."""
    w = {k: v for k, v in scenario['wind'].items() if k not in WIND_COUPLING_KEYS}
    model = w['recorded'].restart() if 'from_bag' in w else \
        DrydenWind(DrydenParams.from_dict({**w, 'seed': scenario['seed'], 'dt': scenario['dt']}))
    return np.array([model.step() for _ in range(n)], dtype=float).reshape(n, 6)


def sim_data(sim, scenario: dict, mode: str, wall_s: float, stop_reason: str | None) -> RunData:
    """The in-process result laid out as ``bag_reader.read_run`` returns the bag of the same run."""
    dt_ns = int(round(scenario['dt'] * 1e9))
    n = len(sim.t)
    ns = np.arange(n, dtype=np.int64) * dt_ns
    x = np.asarray(sim.x, float).reshape(n, 12)
    data = RunData(Path('in-process'))
    data.series[T.POSE] = pose_series(ns, x[:, [0, 2, 4]], x[:, [6, 8, 10]])
    ref_euler = np.column_stack([np.zeros(n), np.zeros(n), np.asarray(sim.ref_yaw, float)])
    data.series[T.REF_POSE] = pose_series(ns, np.asarray(sim.ref_pos, float).reshape(n, 3), ref_euler)
    data.series[T.ATT_REF] = Series(ns, np.asarray(sim.att_ref, float).reshape(n, 3))
    data.series[T.CMD] = Series(ns, np.asarray(sim.u_cmd, float).reshape(n, 4))
    data.series[T.APPLIED] = Series(ns, np.asarray(sim.u_applied, float).reshape(n, 4))
    if scenario.get('wind'):
        data.series[T.WIND] = Series(ns, wind_samples(scenario, n))
    if sim.sensor_pose is not None:    # a realism profile's sensors (and estimator)
        data.series[T.TWIST] = Series(ns, np.asarray(sim.twist, float).reshape(n, 6))
        sp = np.asarray(sim.sensor_pose, float).reshape(n, 7)
        data.series[T.SENSOR_POSE] = Series(ns, np.column_stack([sp[:, :3], quaternions_to_euler(sp[:, 3:7])]))
        data.series[T.SENSOR_TWIST] = Series(ns, np.asarray(sim.sensor_twist, float).reshape(n, 6))
        if sim.odom is not None:
            data.series[T.ODOM] = Series(ns, odometry_rows(sim.odom))
    data.ctrl_status = ctrl_status(ns, mode, sim)
    values = {'steps': n, 'deadline_misses': 0, 'wall_time_s': wall_s,
              'speed_x_realtime': n * scenario['dt'] / wall_s if wall_s > 0 else math.inf}
    data.run_status = {'t_ns': n * dt_ns, 'level': 2 if stop_reason else 0, 'message': stop_reason or 'finished',
                       'values': {k: diag_str(v) for k, v in values.items()}}
    return data


def record_from_sim(sim, scenario: dict, meta: dict, wall_s: float, stop_reason: str | None) -> RunRecord:
    """The record of an in-process run: the same as its bag's (up to the machine's timings)."""
    data = sim_data(sim, scenario, meta['mode'], wall_s, stop_reason)
    return RunRecord.from_data(data, meta, scenario)

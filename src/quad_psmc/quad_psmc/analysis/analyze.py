"""``ros2 run quad_psmc analyze BAG... [--json FILE] [--csv FILE] [--window T0:T1] [--plot DIR] [--salvage] [--quiet]``

docs/model.md §7 metrics from bags, one comparison table for any number of them (Markdown on stdout,
``--csv``, ``--json``), and with ``--plot DIR`` the paper's figures (tracking per axis, inputs
with their bounds, 3-D path, position error, wind), all bags overlaid.

Works on any bag holding the contract's topics (ours or a real ``ros2 bag record``, MCAP or
sqlite3). Scenario, mode, seed and gain set come from the run folder beside the bag
(``scenario.yaml``, ``params/controller.yaml``, as run_scenario.sh leaves them), else from the
bag itself (the mode is in /quad/controller/status). Metrics whose topics are missing are
skipped, and the table says which and why. A damaged bag (every CRC is checked) gets one line
naming the file, the damage and the time range it costs, and a non-zero exit status; with
``--salvage`` its intact part is analysed, with a warning (``damage`` in the metrics). The JSON is
strict: a non-finite number is written as ``null`` and its key listed in ``non_finite``.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.metrics import (
    INPUTS,
    SETTLE_TOL_M,
    armse_deg,
    axis_max_errors_m,
    bound_violations,
    cee,
    chatter_share,
    cse,
    estimator_consistency,
    flatten,
    intersect_windows,
    max_position_error_m,
    prmse_cm,
    settle_time_s,
    timing,
    wind_stats,
)
from quad_psmc.core.model import QuadParams
from quad_psmc.core.reference import flatness_attitude
from quad_psmc.core.step import U_RAW_KEYS
from quad_psmc.core.trajectories import make_trajectory
from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import BagError, RunData
from quad_psmc.io.record import RunArrays, RunRecord
from quad_psmc.io.run_folder import bag_dir, run_dir, run_metadata, run_name, run_scenario  # noqa: F401 - the run API
from quad_psmc.io.scenario import disturbance_windows

#: disturbance windows of a scenario: phase name -> (section, key(s))
PHASES = ('wind', 'mass_variation', 'input_disturbance')
_NO_FALLBACK = ('', 'none', 'false', '0', 'null')


def run_label(m: dict) -> str:
    """The controller as the report names it: mode, ``-sat`` for DSMC with saturation."""
    mode = m.get('mode') or '?'
    return f'{mode}-sat' if mode == 'dsmc' and m.get('saturate') else str(mode)


# --- metrics -------------------------------------------------------------------------------------
def _estimator_metrics(arr: RunArrays, window, out: dict) -> None:
    """With an estimator's /quad/odom (a realism profile, docs/realism.md): its consistency against
    the truth (``estimator``: the NEES of its pose and of its twist, their share inside the 95 %
    interval, the estimate's RMS position and attitude errors)."""
    if arr.has(T.ODOM) and arr.has(T.POSE) and arr.has(T.TWIST):
        _, a = arr.steps([T.POSE, T.TWIST, T.ODOM], window)
        o, pose, twist = a[T.ODOM], a[T.POSE], a[T.TWIST]
        pe = o[:, 0:6] - pose
        pe[:, 3:6] = (pe[:, 3:6] + math.pi) % (2 * math.pi) - math.pi
        te = o[:, 42:48] - twist
        out['estimator'] = estimator_consistency(pe, o[:, 6:42].reshape(-1, 6, 6), te,
                                                 o[:, 48:84].reshape(-1, 6, 6))


def _tracking(arr: RunArrays, window, params, out: dict, skipped: dict | None, full: bool):
    if arr.has(T.REF_POSE):
        t, a = arr.steps([T.POSE, T.REF_POSE], window)
        pos, ref = a[T.POSE][:, :3], a[T.REF_POSE][:, :3]
        out['prmse_cm'] = prmse_cm(ref, pos)
        out['max_position_error_m'] = max_position_error_m(ref, pos)
        out['position_error_max_axis_m'] = axis_max_errors_m(ref, pos)
        if full:
            out['settle_time_s'] = settle_time_s(t / 1e9, ref, pos, SETTLE_TOL_M)
            out['settle_tol_m'] = SETTLE_TOL_M
            out['yaw_error_max_deg'] = float(np.degrees(np.max(np.abs(
                (a[T.REF_POSE][:, 5] - a[T.POSE][:, 5] + math.pi) % (2 * math.pi) - math.pi)))) if len(t) else math.nan
    elif skipped is not None:
        for k in ('prmse_cm', 'max_position_error_m'):
            skipped[k] = f'no {T.REF_POSE}'
    if arr.has(T.ATT_REF):
        _, a = arr.steps([T.POSE, T.ATT_REF], window)
        out['armse_deg'] = armse_deg(a[T.ATT_REF], a[T.POSE][:, 3:6])
    elif skipped is not None:
        skipped['armse_deg'] = f'no {T.ATT_REF}'
    for topic, suffix in ((T.CMD, ''), (T.APPLIED, '_applied')):
        if arr.has(topic):
            tu, a = arr.steps([topic], window)
            u = a[topic]
            out['cse' + suffix] = cse(u)
            out['cee' + suffix] = cee(u)
            if not suffix:
                dt = float(np.median(np.diff(tu))) / 1e9 if len(tu) > 1 else 0.01
                out['chatter_share'] = chatter_share(u, dt)
            out['bound_violations' + ('_cmd' if not suffix else suffix)] = bound_violations(u, params)
        elif skipped is not None:
            for k in ('cse', 'cee', 'bound_violations'):
                skipped[k + (suffix or ('_cmd' if k == 'bound_violations' else ''))] = f'no {topic}'
    if full:
        _estimator_metrics(arr, window, out)


def _honest_extras(arr: RunArrays, window, params, out: dict) -> None:
    """The optimiser's own first input before clipping (``u_raw_*`` status keys, MPCs only) against
    eq. 28, and PSMC's terminal-band activity: the share of its solved steps with the band's slack on."""
    raw = [arr.status_series(k, window) for k in U_RAW_KEYS]
    n = min(len(r) for r in raw)
    if n:
        u = np.column_stack([r[:n] for r in raw])
        u = u[np.all(np.isfinite(u), axis=1)]
        out['u_raw_steps'] = int(len(u))
        out['bound_violations_raw'] = bound_violations(u, params)
    band = arr.status_strings('terminal_band_active', window)
    if band:
        out['terminal_band_share'] = sum(v == 'True' for v in band) / len(band)


def _common_armse(arr: RunArrays, window, scenario: dict, params, out: dict) -> None:
    """ARMSE against one attitude reference for every controller: roll and pitch from the flatness
    map of the reference trajectory's acceleration, yaw the reference yaw (``armse_common_deg``);
    ``armse_deg`` stays the error against the controller's own published attitude reference."""
    t, a = arr.steps([T.POSE], window)
    if not len(t):
        return
    traj = make_trajectory(**scenario['trajectory'])
    ts = t / 1e9
    ref = traj.preview(0.0, 1, 0.0)
    acc = np.array([traj.preview(float(x), 1, 0.0).acc[0] for x in ts]) if len(ts) < 2 else None
    if acc is None:
        dt = float(scenario.get('dt', ts[1] - ts[0]))
        full = traj.preview(0.0, int(round(ts[-1] / dt)) + 1, dt)
        idx = np.clip(np.round(ts / dt).astype(int), 0, len(full) - 1)
        acc, yaw = full.acc[idx], full.yaw[idx]
    else:
        yaw = np.full(len(ts), ref.yaw[0])
    phi, theta, _ = flatness_attitude(acc, yaw, params.g)
    out['armse_common_deg'] = armse_deg(np.column_stack([phi, theta, yaw]), a[T.POSE][:, 3:6])


def _controller(arr: RunArrays, window, params, out: dict, skipped: dict) -> None:
    """What the controller status says: compute time, fallbacks, solver statuses, rescues."""
    ms = arr.status_series('compute_time_ms', window)
    if not len(ms):
        skipped['compute_time_ms'] = f'no {T.CTRL_STATUS}'
        return
    out['compute_time_ms'] = timing(ms)
    fb = arr.status_series('fallbacks_total', window)
    if len(fb):
        out['fallbacks'] = int(np.nanmax(fb)) if np.isfinite(fb).any() else 0
    fbs = arr.status_strings('fallback', window)
    if fbs:
        out['fallback_steps'] = sum(1 for v in fbs if v.strip().lower() not in _NO_FALLBACK)
    st = arr.status_strings('solver_status', window)
    if st:
        counts = {}
        for v in st:
            counts[v] = counts.get(v, 0) + 1
        out['solver_status_counts'] = dict(sorted(counts.items(), key=lambda kv: -kv[1]))
    for key in ('safe_holds', 'rescues'):   # running counters of the controller's step
        counter = arr.status_series(key, window)
        out[key] = int(np.nanmax(counter)) if len(counter) else 0
    _honest_extras(arr, window, params, out)


def _plant(run_status: dict | None, out: dict, skipped: dict) -> None:
    """The plant's last word: how the run ended, its deadline misses and timings."""
    if not run_status:
        skipped['run_status'] = f'no {T.RUN_STATUS} (bag not recorded by quad_psmc, or run cut short)'
        return
    v = run_status['values']
    out['run_status'] = run_status['message']
    for key in ('deadline_misses', 'sched_priority'):
        if key in v:
            out[key] = int(float(v[key]))
    for key in ('speed_x_realtime', 'wall_time_s', 'startup_s', 'first_step_unix_s'):
        if key in v:
            out[key] = float(v[key])


def _phases(arr: RunArrays, windows: dict, window, params) -> dict:
    """The tracking and input metrics again inside each disturbance window of the scenario."""
    phases = {}
    for name, w in windows.items():
        w = intersect_windows(w, window)
        if w is None:
            continue
        ph = {'window_s': list(w)}
        t, _ = arr.steps([T.POSE], w)
        ph['steps'] = int(len(t))
        if len(t):
            _tracking(arr, w, params, ph, None, full=False)
            for k in ('bound_violations_applied', 'cse_applied', 'cee_applied'):
                ph.pop(k, None)
        phases[name] = ph
    return phases


def metrics_from_record(rec: RunRecord, window=None, params: QuadParams | None = None) -> dict:
    """docs/model.md §7 metrics of one run's record (optionally inside ``window`` = (t0, t1) s)."""
    params = params or QuadParams()
    arr, scenario = rec.arrays, rec.scenario
    out = {'bag': rec.source, **rec.meta}
    skipped = {}
    modes = list(dict.fromkeys(arr.status_strings('mode')))
    if modes and not out.get('mode'):
        out['mode'] = modes[0] if len(modes) == 1 else '+'.join(modes)
    if len(modes) > 1:
        out['modes_seen'] = modes
    if 'saturate' not in out and any(v == 'True' for v in arr.status_strings('saturated')):
        out['saturate'] = True
    if not arr.has(T.POSE):
        raise BagError(f'{rec.source}: no {T.POSE} messages; nothing to analyse')
    steps_t, _ = arr.steps([T.POSE], window)
    out['steps'] = int(len(steps_t))
    if len(steps_t):
        out['t0_s'], out['t1_s'] = float(steps_t[0] / 1e9), float(steps_t[-1] / 1e9)
    _tracking(arr, window, params, out, skipped, full=True)
    _controller(arr, window, params, out, skipped)
    if scenario and scenario.get('trajectory'):
        _common_armse(arr, window, scenario, params, out)
    windows = disturbance_windows(scenario)
    if arr.has(T.WIND):
        _, a = arr.steps([T.WIND], window)
        out['wind'] = wind_stats(a[T.WIND])
    elif 'wind' in windows:
        skipped['wind'] = f'no {T.WIND} (the scenario has wind)'
    _plant(rec.run_status, out, skipped)
    phases = _phases(arr, windows, window, params)
    if phases:
        out['phases'] = phases
    if window is not None:
        out['window_s'] = list(window)
    out['skipped'] = skipped
    if rec.damage:
        out['damage'] = rec.damage
    if rec.warnings:
        out['warnings'] = rec.warnings
    return out


def metrics_from_data(data: RunData, meta: dict | None = None, window=None, params: QuadParams | None = None,
                      scenario: dict | None = None) -> dict:
    """The metrics of one bag's data: :func:`metrics_from_record` of its record."""
    return metrics_from_record(RunRecord.from_data(data, meta, scenario), window, params)


def analyze_bag(bag, window=None, params: QuadParams | None = None, salvage: bool = False) -> dict:
    """docs/model.md §7 metrics of one bag (optionally inside ``window`` = (t0, t1) s of simulation time)."""
    return load_run(bag, window, params, salvage).metrics


@dataclass
class Run:
    """One analysed run: its metrics, record, data and scenario (for the plots)."""
    bag: Path
    metrics: dict
    data: RunData
    scenario: dict | None
    record: RunRecord | None = None

    @property
    def label(self) -> str:
        return run_label(self.metrics)


def load_run(bag, window=None, params: QuadParams | None = None, salvage: bool = False) -> Run:
    rec, data = RunRecord.from_bag(Path(bag), salvage=salvage)
    return Run(Path(bag), metrics_from_record(rec, window, params), data, rec.scenario, rec)


# --- tables --------------------------------------------------------------------------------------
def metric_columns():
    """(column title, getter) of the analyser's tables, in order: identity, tracking, effort, timing."""
    cols = [('run', lambda r: run_name(r['bag'])), ('scenario', lambda r: r.get('scenario')),
            ('mode', lambda r: run_label(r) if r.get('mode') else None), ('gains', lambda r: r.get('gain_set')),
            ('seed', lambda r: r.get('seed')),
            ('steps', lambda r: r.get('steps')), ('PRMSE cm', lambda r: r.get('prmse_cm')),
            ('ARMSE deg', lambda r: r.get('armse_deg')), ('max err m', lambda r: r.get('max_position_error_m')),
            ('settle s', lambda r: r.get('settle_time_s'))]
    for i, name in enumerate(INPUTS):
        cols.append((f'CSE {name}', lambda r, i=i: (r.get('cse') or [None] * 4)[i]))
    for i, name in enumerate(INPUTS):
        cols.append((f'CEE {name}', lambda r, i=i: (r.get('cee') or [None] * 4)[i]))
    cols += [('t mean ms', lambda r: (r.get('compute_time_ms') or {}).get('mean')),
             ('t p99 ms', lambda r: (r.get('compute_time_ms') or {}).get('p99')),
             ('cmd viol', lambda r: (r.get('bound_violations_cmd') or {}).get('any_steps')),
             ('fallbacks', lambda r: r.get('fallbacks')),
             ('status', lambda r: r.get('run_status'))]
    return cols


def markdown_table(rows: list[dict]) -> str:
    cols = metric_columns()
    lines = ['| ' + ' | '.join(c for c, _ in cols) + ' |', '|' + '---|' * len(cols)]
    for r in rows:
        lines.append('| ' + ' | '.join(fmt_sig(f(r), 4, strip=True) for _, f in cols) + ' |')
    notes = [f"- {run_name(r['bag'])}: skipped {k} ({why})" for r in rows for k, why in r.get('skipped', {}).items()]
    return '\n'.join(lines + notes)


def flat_csv(flat: list[dict]) -> str:
    """CSV of flat dicts: one column per key in order of first appearance, '' where a row has none."""
    keys = list(dict.fromkeys(k for f in flat for k in f))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator='\n')
    w.writeheader()
    for f in flat:
        w.writerow({k: ('' if v is None else v) for k, v in f.items()})
    return buf.getvalue()


def csv_text(rows: list[dict]) -> str:
    """Every metric as a column (``cse.T``, ``compute_time_ms.p99``, ``phases.wind.prmse_cm``...)."""
    return flat_csv([flatten(r) for r in rows])


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


def _finite(v, key: str, flags: list):
    """``v`` with every non-finite number replaced by None; their keys appended to ``flags``."""
    if isinstance(v, dict):
        return {k: _finite(x, f'{key}.{k}' if key else str(k), flags) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x, f'{key}[{i}]', flags) for i, x in enumerate(v)]
    if isinstance(v, (float, np.floating)) and not math.isfinite(v):
        flags.append(key)
        return None
    return v


def strict_row(row: dict) -> dict:
    """A metrics dict that is valid JSON: NaN/inf -> null, listed in ``non_finite``."""
    flags: list = []
    out = _finite(row, '', flags)
    if flags:
        out['non_finite'] = flags
    return out


def json_text(rows: list[dict]) -> str:
    rows = [strict_row(r) for r in rows]
    return json.dumps(rows[0] if len(rows) == 1 else rows, indent=2, default=_json_default, allow_nan=False) + '\n'


def parse_window(text: str):
    try:
        a, b = (float(x) for x in text.split(':'))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be T0:T1 in seconds, got '{text}'") from None
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise argparse.ArgumentTypeError(f"window needs T1 > T0, got '{text}'")
    return a, b

"""``ros2 run quad_psmc analyze BAG... [--json FILE] [--window T0:T1]``: SPEC 7 metrics from bags.

Works on any bag holding the contract's topics (ours or a real ``ros2 bag record``, MCAP or
sqlite3). Metrics whose topics are missing are skipped, and the table says which and why.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from . import topics as T
from .bag_reader import BagError, align, read_run, status_series
from .metrics import INPUTS, bound_violations, cee, cse, timing
from .metrics import armse_deg, max_position_error_m, prmse_cm
from .model import QuadParams


def run_metadata(bag: Path) -> dict:
    """Scenario, mode and seed from the run folder's scenario.yaml (written by run_scenario.sh)."""
    f = bag.parent / 'scenario.yaml'
    if f.is_file():
        try:
            s = yaml.safe_load(f.read_text()) or {}
            return {'scenario': s.get('name'), 'mode': s.get('mode'), 'seed': s.get('seed')}
        except yaml.YAMLError:
            pass
    return {}


def analyze_bag(bag, window=None, params: QuadParams | None = None) -> dict:
    params = params or QuadParams()
    bag = Path(bag)
    data = read_run(bag)
    out = {'bag': str(bag), **run_metadata(bag)}
    skipped = {}
    if data.ctrl_status and not out.get('mode'):
        out['mode'] = data.ctrl_status[-1][3].get('mode')
    if not data.has(T.POSE):
        raise BagError(f'{bag}: no {T.POSE} messages; nothing to analyse')
    steps_t, _ = align(data, [T.POSE], window)
    out['steps'] = int(len(steps_t))
    if data.has(T.REF_POSE):
        _, a = align(data, [T.POSE, T.REF_POSE], window)
        pos, ref = a[T.POSE][:, :3], a[T.REF_POSE][:, :3]
        out['prmse_cm'] = prmse_cm(ref, pos)
        out['max_position_error_m'] = max_position_error_m(ref, pos)
    else:
        skipped['prmse_cm'] = skipped['max_position_error_m'] = f'no {T.REF_POSE}'
    if data.has(T.ATT_REF):
        _, a = align(data, [T.POSE, T.ATT_REF], window)
        out['armse_deg'] = armse_deg(a[T.ATT_REF], a[T.POSE][:, 3:6])
    else:
        skipped['armse_deg'] = f'no {T.ATT_REF}'
    for topic, suffix in ((T.CMD, ''), (T.APPLIED, '_applied')):
        if data.has(topic):
            _, a = align(data, [topic], window)
            u = a[topic]
            out['cse' + suffix] = cse(u)
            out['cee' + suffix] = cee(u)
            out['bound_violations' + ('_cmd' if not suffix else suffix)] = bound_violations(u, params)
        else:
            for k in ('cse', 'cee'):
                skipped[k + suffix] = f'no {topic}'
    ms = status_series(data, 'compute_time_ms', window)
    if len(ms):
        out['compute_time_ms'] = timing(ms)
        fb = status_series(data, 'fallbacks_total', window)
        if len(fb):
            out['fallbacks'] = int(np.nanmax(fb)) if np.isfinite(fb).any() else 0
        holds = status_series(data, 'safe_holds', window)
        out['safe_holds'] = int(np.nanmax(holds)) if len(holds) else 0
    else:
        skipped['compute_time_ms'] = f'no {T.CTRL_STATUS}'
    if data.run_status:
        v = data.run_status['values']
        out['run_status'] = data.run_status['message']
        for key in ('deadline_misses',):
            if key in v:
                out[key] = int(float(v[key]))
        for key in ('speed_x_realtime', 'wall_time_s', 'startup_s', 'first_step_unix_s'):
            if key in v:
                out[key] = float(v[key])
    else:
        skipped['run_status'] = f'no {T.RUN_STATUS} (bag not recorded by quad_psmc, or run cut short)'
    if window is not None:
        out['window_s'] = list(window)
    out['skipped'] = skipped
    return out


def _fmt(v, digits=4):
    if v is None:
        return '-'
    if isinstance(v, float):
        return f'{v:.{digits}g}' if math.isfinite(v) else str(v)
    return str(v)


def markdown_table(rows: list[dict]) -> str:
    cols = [('bag', lambda r: Path(r['bag']).parent.name or r['bag']), ('mode', lambda r: r.get('mode')),
            ('steps', lambda r: r.get('steps')), ('PRMSE cm', lambda r: r.get('prmse_cm')),
            ('ARMSE deg', lambda r: r.get('armse_deg')), ('max err m', lambda r: r.get('max_position_error_m'))]
    for i, name in enumerate(INPUTS):
        cols.append((f'CSE {name}', lambda r, i=i: (r.get('cse') or [None] * 4)[i]))
    for i, name in enumerate(INPUTS):
        cols.append((f'CEE {name}', lambda r, i=i: (r.get('cee') or [None] * 4)[i]))
    cols += [('t mean ms', lambda r: (r.get('compute_time_ms') or {}).get('mean')),
             ('t p99 ms', lambda r: (r.get('compute_time_ms') or {}).get('p99')),
             ('cmd viol', lambda r: (r.get('bound_violations_cmd') or {}).get('any_steps'))]
    lines = ['| ' + ' | '.join(c for c, _ in cols) + ' |', '|' + '---|' * len(cols)]
    for r in rows:
        lines.append('| ' + ' | '.join(_fmt(f(r)) for _, f in cols) + ' |')
    notes = [f"- {Path(r['bag']).parent.name}: skipped {k} ({why})" for r in rows for k, why in r['skipped'].items()]
    return '\n'.join(lines + notes)


def parse_window(text: str):
    try:
        a, b = (float(x) for x in text.split(':'))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be T0:T1 in seconds, got '{text}'") from None
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise argparse.ArgumentTypeError(f"window needs T1 > T0, got '{text}'")
    return a, b


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='analyze', description='SPEC 7 metrics of quad_psmc bags')
    ap.add_argument('bags', nargs='+', metavar='BAG')
    ap.add_argument('--json', metavar='FILE', help='write the metrics as JSON (one object per bag)')
    ap.add_argument('--window', type=parse_window, metavar='T0:T1', help='restrict metrics to a time window (s)')
    ap.add_argument('--quiet', action='store_true', help='no table on stdout')
    args = ap.parse_args(argv)
    rows = []
    try:
        for bag in args.bags:
            rows.append(analyze_bag(bag, args.window))
    except BagError as exc:
        print(f'analyze: error: {exc}', file=sys.stderr)
        return 1
    if args.json:
        Path(args.json).write_text(json.dumps(rows[0] if len(rows) == 1 else rows, indent=2) + '\n')
    if not args.quiet:
        print(markdown_table(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Campaign statistics: per (scenario, mode, gain set) the median, mean and a 95 % bootstrap
confidence interval of each key metric, and the divergence rate. Pure functions over rows.

Statistics are over the ``finished`` runs (a diverged run's metrics cover only the time until it
diverged; the divergence rate counts those runs); ``fault`` runs have no result and are counted
apart. The interval is a seeded percentile bootstrap of the median (``analysis.bootstrap.bootstrap_ci``).
"""
from __future__ import annotations

import json
import math

import numpy as np

from quad_psmc.analysis.analyze import flat_csv
from quad_psmc.analysis.bootstrap import bootstrap_ci
from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.metrics import INPUTS

GROUP = ('scenario', 'mode', 'gain_set')
KEY_METRICS = ('prmse_cm', 'max_position_error_m', 'armse_deg',
               *(f'cse.{u}' for u in INPUTS), *(f'cee.{u}' for u in INPUTS),
               'compute_time_ms.mean', 'compute_time_ms.p99', 'bound_violations_cmd.any_steps', 'fallbacks',
               'phases.wind.max_position_error_m', 'phases.mass_variation.max_position_error_m',
               'phases.input_disturbance.max_position_error_m', 'settle_time_s')
#: the columns of the Markdown table (the CSV and JSON hold every key metric)
TABLE_METRICS = ('prmse_cm', 'max_position_error_m', 'armse_deg', 'phases.wind.max_position_error_m')


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def group_rows(rows) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in GROUP), []).append(r)
    return groups


def summarize(rows, metrics=KEY_METRICS, n_boot: int = 10000, seed: int = 0, level: float = 0.95) -> list[dict]:
    """One dict per (scenario, mode, gain set), in first-seen order."""
    out = []
    for key, rs in group_rows(rows).items():
        fin = [r for r in rs if r.get('status') == 'finished']
        div = sum(r.get('status') == 'diverged' for r in rs)
        s = dict(zip(GROUP, key), runs=len(rs), finished=len(fin), diverged=div,
                 faults=sum(r.get('status') == 'fault' for r in rs),
                 divergence_rate=div / (len(fin) + div) if fin or div else math.nan)
        for m in metrics:
            x = np.array([_num(r.get(m)) for r in fin])
            x = x[np.isfinite(x)]
            if not len(x):
                continue
            lo, hi = bootstrap_ci(x, np.median, level, n_boot, seed)
            s[m] = {'n': int(len(x)), 'median': float(np.median(x)), 'mean': float(np.mean(x)),
                    'ci_lo': lo, 'ci_hi': hi}
        out.append(s)
    return out


def _flat(s: dict) -> dict:
    row = {}
    for k, v in s.items():
        if isinstance(v, dict):
            row.update({f'{k}.{a}': b for a, b in v.items()})
        else:
            row[k] = v
    return row


def summary_csv(summary: list[dict]) -> str:
    return flat_csv([_flat(s) for s in summary])


def summary_json(summary: list[dict]) -> str:
    return json.dumps(summary, indent=2) + '\n'


def _g(v) -> str:
    return fmt_sig(v, strip=True, nonfinite='-')


def summary_markdown(summary: list[dict], metrics=TABLE_METRICS) -> str:
    """Median [95 % CI of the median] per metric, divergence rate, run counts."""
    shown = [m for m in metrics if any(m in s for s in summary)]
    head = ['scenario', 'mode', 'gains', 'runs', 'diverged', 'faults'] + [f'{m} median [95% CI]' for m in shown]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for s in summary:
        cells = [s['scenario'], s['mode'], s['gain_set'], str(s['runs']),
                 f"{s['diverged']} ({_g(100 * s['divergence_rate'])} %)" if s['diverged'] else '0', str(s['faults'])]
        for m in shown:
            v = s.get(m)
            cells.append(f"{_g(v['median'])} [{_g(v['ci_lo'])}, {_g(v['ci_hi'])}]" if v else '-')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'

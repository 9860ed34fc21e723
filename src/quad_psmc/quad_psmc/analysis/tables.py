"""Tables for people (pure): the analyser's metrics dicts as aligned text, rounded to three
significant digits, units in the header.

- :func:`compact_table`: one block per scenario and gain set (a title line with the duration
  and the disturbance windows), the key columns (controller, PRMSE, ARMSE, max error, max error
  inside each disturbance window, CEE per input, p99 compute time, bound violations), fitted
  into ``width`` columns by leaving out the least important columns first; run faults,
  fallbacks and skipped metrics as notes below.
- :func:`wide_table`: every column of ``analyze.markdown_table`` plus the disturbance windows,
  aligned the same way, no width limit.
- ``markdown=True`` renders either as a Markdown table instead.
"""
from __future__ import annotations

import textwrap
from dataclasses import dataclass
from collections.abc import Callable

from quad_psmc.analysis.analyze import metric_columns, run_label
from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.io.run_folder import run_name
from quad_psmc.analysis.metrics import INPUTS

#: the disturbance windows as the tables name them
PHASE_NAMES = {'wind': 'gusts', 'mass_variation': 'mass', 'input_disturbance': 'du'}
PHASE_TITLES = {'wind': 'wind gusts', 'mass_variation': 'mass/inertia variation', 'input_disturbance': 'input '
                'disturbance du'}
_UNITS = {'T': 'N^2', 'tau_x': '(N m)^2', 'tau_y': '(N m)^2', 'tau_z': '(N m)^2'}


@dataclass
class Column:
    header: tuple[str, ...]          # header lines (name, then unit)
    get: Callable[[dict], object]
    priority: int = 0                # higher: left out first when the table is too wide
    align: str = '>'


def _phase_get(name, key):
    return lambda r: ((r.get('phases') or {}).get(name) or {}).get(key)


def compact_columns(rows: list[dict], labels: list[str]) -> list[Column]:
    """The key columns for ``rows`` (one group: same scenario and gain set)."""
    lab = dict(zip(map(id, rows), labels))
    cols = [Column(('controller', ''), lambda r: lab[id(r)], align='<'),
            Column(('PRMSE', '[cm]'), lambda r: r.get('prmse_cm')),
            Column(('ARMSE', '[deg]'), lambda r: r.get('armse_deg'), priority=2),
            Column(('max err', '[m]'), lambda r: r.get('max_position_error_m'), priority=1)]
    phases = list(dict.fromkeys(p for r in rows for p in (r.get('phases') or {})))
    for p in phases:
        cols.append(Column(('max err', f'{PHASE_NAMES.get(p, p)} [m]'), _phase_get(p, 'max_position_error_m')))
    for j, name in enumerate(INPUTS):
        cols.append(Column((f'CEE {name}', f'[{_UNITS[name]}]'), lambda r, j=j: (r.get('cee') or [None] * 4)[j]))
    cols.append(Column(('compute', 'p99 [ms]'), lambda r: (r.get('compute_time_ms') or {}).get('p99')))
    cols.append(Column(('bound', 'viol.'), lambda r: (r.get('bound_violations_cmd') or {}).get('any_steps')))
    return cols


def wide_columns(rows: list[dict]) -> list[Column]:
    """Every column of the Markdown table, then each disturbance window's PRMSE and max error."""
    cols = []
    for name, get in metric_columns():
        words = name.split(' ')
        unit = words[-1] if len(words) > 1 and words[-1] in ('cm', 'deg', 'm', 's', 'ms') else ''
        head = (' '.join(words[:-1]) if unit else name, f'[{unit}]' if unit else '')
        cols.append(Column(head, get, align='<' if name in ('run', 'scenario', 'mode', 'gains', 'status') else '>'))
    phases = list(dict.fromkeys(p for r in rows for p in (r.get('phases') or {})))
    for p in phases:
        n = PHASE_NAMES.get(p, p)
        cols += [Column((f'PRMSE {n}', '[cm]'), _phase_get(p, 'prmse_cm')),
                 Column((f'max err {n}', '[m]'), _phase_get(p, 'max_position_error_m'))]
    return cols


def _cell(v) -> str:
    return fmt_sig(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else ('-' if v is None else str(v))


def render(rows: list[dict], cols: list[Column], markdown: bool = False, sep: str = '  ') -> list[str]:
    cells = [[_cell(c.get(r)) for c in cols] for r in rows]
    if markdown:
        head = [' '.join(h for h in c.header if h) for c in cols]
        return ['| ' + ' | '.join(head) + ' |', '|' + '|'.join('---:' if c.align == '>' else '---' for c in cols)
                + '|'] + ['| ' + ' | '.join(row) + ' |' for row in cells]
    nhead = max(len(c.header) for c in cols)
    heads = [tuple(c.header) + ('',) * (nhead - len(c.header)) for c in cols]
    widths = [max([len(h) for h in heads[i]] + [len(row[i]) for row in cells]) for i in range(len(cols))]
    lines = []
    for k in range(nhead):
        lines.append(sep.join(f'{heads[i][k]:{c.align}{widths[i]}}' for i, c in enumerate(cols)).rstrip())
    for row in cells:
        lines.append(sep.join(f'{row[i]:{c.align}{widths[i]}}' for i, c in enumerate(cols)).rstrip())
    return lines


def fit(rows: list[dict], cols: list[Column], width: int) -> tuple[list[str], list[Column]]:
    """Render, leaving out the highest-priority columns until the lines fit ``width`` (then
    closing the gaps to one space)."""
    cols = list(cols)
    while True:
        lines = render(rows, cols)
        if max(map(len, lines)) <= width:
            return lines, cols
        if not any(c.priority for c in cols):
            return render(rows, cols, sep=' '), cols
        worst = max(c.priority for c in cols)
        cols = [c for c in cols if c.priority != worst]


def row_labels(rows: list[dict]) -> list[str]:
    """The controller (``dsmc-sat`` for DSMC with saturation), told apart by seed or run name
    where several rows share it."""
    labels = [run_label(r) if r.get('mode') else run_name(r['bag']) for r in rows]
    out = []
    for r, lab in zip(rows, labels):
        same = [x for x, y in zip(rows, labels) if y == lab]
        if len(same) > 1:
            seeds = {x.get('seed') for x in same}
            lab = f"{lab} seed {r.get('seed')}" if len(seeds) == len(same) else f"{lab} {run_name(r['bag'])}"
        out.append(lab)
    return out


def groups(rows: list[dict]) -> list[tuple[tuple, list[dict]]]:
    """Rows by (scenario, gain set), in first-seen order."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r.get('scenario'), r.get('gain_set')), []).append(r)
    return list(out.items())


def group_title(key: tuple, rows: list[dict]) -> str:
    scen, gain = key
    parts = [scen or 'scenario unknown']
    if gain:
        parts.append(f'gains {gain}')
    dur = max((r.get('t1_s') or 0) - (r.get('t0_s') or 0) for r in rows)
    dt = min((r['t1_s'] - r['t0_s']) / (r['steps'] - 1) for r in rows if r.get('steps', 0) > 1) \
        if any(r.get('steps', 0) > 1 for r in rows) else 0.0
    if dur > 0:
        parts.append(f'{dur + dt:.3g} s')
    title = ', '.join(parts)
    windows = {}
    for r in rows:
        for p, ph in (r.get('phases') or {}).items():
            windows.setdefault(p, ph.get('window_s'))
    if windows:
        title += '; ' + ', '.join(f'{PHASE_TITLES.get(p, p)} {w[0]:g}-{w[1]:g} s' for p, w in windows.items() if w)
    return title


def notes(rows: list[dict], labels: list[str], width: int) -> list[str]:
    out = []
    for r, lab in zip(rows, labels):
        if r.get('run_status') not in (None, 'finished'):
            out.append(f"{lab}: run ended: {r['run_status']}")
        if r.get('fallback_steps') or r.get('safe_holds'):
            out.append(f"{lab}: {r.get('fallback_steps') or 0} fallback steps, {r.get('safe_holds') or 0} safe holds")
        for k, why in (r.get('skipped') or {}).items():
            out.append(f'{lab}: skipped {k} ({why})')
    return [ln for n in out for ln in textwrap.wrap(n, width, initial_indent='  - ', subsequent_indent='    ')]


def compact_table(rows: list[dict], width: int = 100, markdown: bool = False) -> str:
    blocks, dropped = [], set()
    for key, grp in groups(rows):
        labels = row_labels(grp)
        cols = compact_columns(grp, labels)
        if markdown:
            lines = render(grp, cols, markdown=True)
            title = f'**{group_title(key, grp)}**'
        else:
            lines, kept = fit(grp, cols, width)
            dropped |= {' '.join(h for h in c.header if h) for c in cols if c not in kept}
            title = '\n'.join(textwrap.wrap(group_title(key, grp), width, subsequent_indent='  '))
        blocks.append('\n'.join([title] + (['', *lines] if markdown else lines) + notes(grp, labels, width)))
    text = '\n\n'.join(blocks)
    if markdown:
        return text
    foot = ('PRMSE eq. 30, ARMSE eq. 31, CEE eq. 29 (sum of squared input steps); bound viol.: steps with a '
            'commanded input beyond eq. 28.')
    if dropped:
        foot += f" Left out to fit {width} columns: {', '.join(sorted(dropped))}."
    foot += ' All columns: --wide; for machines: --format md|csv|json.'
    return text + '\n\n' + '\n'.join(textwrap.wrap(foot, width))


def wide_table(rows: list[dict], markdown: bool = False) -> str:
    lines = render(rows, wide_columns(rows), markdown=markdown)
    labels = row_labels(rows)
    return '\n'.join(lines + notes(rows, labels, 1000))

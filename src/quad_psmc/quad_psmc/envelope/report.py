"""The report section "Where each controller fails", written from an envelope's CSV. Pure.

``report_lines(DIR)`` returns its Markdown lines (the study report includes them);
``envelope-summary DIR`` writes them to ``DIR/envelope.md`` beside the figures.

The abstract says PSMC is robust to model uncertainties and disturbances. Read against its two
parents, that is decided per axis and direction from the boundaries: **holds** when PSMC's 95 %
interval lies entirely beyond the rival's (PSMC takes more before it fails), **does not hold**
when it lies entirely short of it, **inconclusive** when the intervals overlap, **not tested**
when neither controller fails within the range. Against both parents: holds if it holds against
each, does not hold if it fails against either, else inconclusive.
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np

from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.envelope.runner import META_NAME
from quad_psmc.envelope.summary import CLAIMED, RIVALS, AxisBoundary, boundaries, load, probe_stats, slice_grid, \
    sobol_indices, verdicts
from quad_psmc.envelope.table import CSV_NAME

TITLE = 'Where each controller fails'


def _v(x) -> str:
    return fmt_sig(x, 3, strip=True)


def boundary_cell(b: AxisBoundary) -> str:
    """``estimate [low, high]`` in axis values; ``> end`` when no probe failed; ``…`` for an open end."""
    lo, hi = b.interval
    ends = ['…' if not math.isfinite(x) else _v(x) for x in (lo, hi)]
    if b.estimate is None:
        return f'beyond {_v(b.end)} [{ends[0]}, {ends[1]}]'
    return f'{_v(b.estimate)} [{ends[0]}, {ends[1]}]'


def _intro(cfg) -> list[str]:
    f = cfg.failure
    seeds = f'{len(cfg.seeds)} seeds ({cfg.seeds[0]}-{cfg.seeds[-1]})' if len(cfg.seeds) > 1 else f'seed {cfg.seeds[0]}'
    return [
        f'## {TITLE}', '',
        f'Base scenario `{cfg.base}`' + (f" with {', '.join(f'{k}={v}' for k, v in cfg.params.items())}"
                                         if cfg.params else '') +
        f', gain set `{cfg.gain_set}`, {seeds} per probe' + (f', realism `{cfg.realism}`' if cfg.realism else '') + '.',
        f'A run **fails** if it diverges (position error above {f.divergence_limit_m:g} m or a non-finite state) '
        f'or finishes with a PRMSE above {f.prmse_cap_cm:g} cm, or its state estimator diverges (with a realism '
        'profile); a command outside eq. 28 is counted apart, not as a failure; other faults count in neither.',
        f'Each axis is moved alone from the scenario\'s value towards each end of its range: the end first, then '
        f'{cfg.depth} bisection steps, so a boundary is bracketed to 1/{2 ** cfg.depth} of the way. A boundary is '
        'where survival over the seeds crosses 1/2; its 95 % interval runs from the farthest probe whose Wilson '
        'interval lies above 1/2 to the nearest one whose interval lies below it (`…`: open, no such probe).', '']


def _boundary_table(cfg, bounds, verdict) -> list[str]:
    modes = list(cfg.modes)
    by = {(b.axis, b.direction, b.mode): b for b in bounds}
    rivals = [r for r in RIVALS if r in modes] if CLAIMED in modes else []
    head = ['axis', 'unit', 'nominal', 'towards'] + [m.upper() for m in modes] + \
        [f'PSMC vs {r.upper()}' for r in rivals] + (['claim'] if rivals else [])
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for s in cfg.searches():
        a = cfg.axis(s.axis)
        cells = [a.name, a.axis.unit, _v(a.nominal), _v(s.end)]
        cells += [boundary_cell(by[(s.axis, s.direction, m)]) for m in modes]
        v = verdict.get((s.axis, s.direction), {})
        cells += [v.get(r, '-') for r in rivals] + ([f"**{v.get('claim', '-')}**"] if rivals else [])
        lines.append('| ' + ' | '.join(cells) + ' |')
    return lines + ['']


def _prmse_cell(st, cap_cm: float) -> str:
    """Median and largest PRMSE (cm) of a probe's runs that flew to their end, whatever the cap
    decided, with how many of them are over the cap and how many runs did not finish."""
    done = [x for x in st.finished_prmse if math.isfinite(x)]
    if not done:
        return 'none finished' if st.unfinished else '-'
    text = f'{_v(float(np.median(done)))} / {_v(max(done))}'
    over = sum(x > cap_cm for x in done)
    notes = ([f'{over} over the cap'] if over else []) + ([f'{st.unfinished} did not finish'] if st.unfinished else [])
    return text + (f" ({', '.join(notes)})" if notes else '')


def _nominal_lines(cfg, stats) -> list[str]:
    lines = ['Survival at the scenario as given, with the PRMSE of its runs that flew to their end (median and '
             'largest over the seeds: a cap is a failure rule only where the nominal runs stay inside it), and '
             'commands outside eq. 28 over every run of the envelope:', '',
             '| controller | survived at nominal | Wilson 95 % | PRMSE at nominal, median / largest (cm) | runs '
             '| failed | command outside eq. 28 |',
             '|---|---|---|---|---|---|---|']
    for m in cfg.modes:
        st = stats.get((f'{cfg.base}@nominal', m))
        mine = [s for (p, mm), s in stats.items() if mm == m]
        runs, failed = sum(s.n for s in mine), sum(s.n - s.survived for s in mine)
        cmd = sum(s.cmd_outside for s in mine)
        if st is None or not st.n:
            lines.append(f'| {m.upper()} | not flown | - | - | {runs} | {failed} | {cmd} |')
            continue
        lo, hi = st.interval
        prmse = _prmse_cell(st, cfg.failure.prmse_cap_cm)
        lines.append(f'| {m.upper()} | {st.survived}/{st.n} | [{_v(lo)}, {_v(hi)}] | {prmse} | {runs} | {failed} '
                     f'| {cmd} |')
    return lines + ['']


def _claim_lines(verdict) -> list[str]:
    if not verdict:
        return ['The robustness claim is not decided here: it needs PSMC and at least one of DSMC, NMPC.', '']
    counts = {}
    for v in verdict.values():
        counts[v['claim']] = counts.get(v['claim'], 0) + 1
    n = len(verdict)
    parts = ', '.join(f'{k} on {c} of {n}' for k, c in sorted(counts.items(), key=lambda kv: -kv[1]))
    overall = 'holds' if counts.get('holds') == n else 'does not hold' if counts.get('does not hold') \
        else 'not tested' if counts.get('not tested') == n else 'inconclusive'
    return [f"**The abstract's robustness claim** (PSMC's boundary beyond DSMC's and NMPC's): {parts} axis "
            f'directions; overall **{overall}** (it holds only where it holds on every direction, and does not '
            'hold where PSMC fails first on any).', '']


def most_sensitive(names, total, total_ci) -> str:
    """The factor with the largest total index, named only when its 95 % interval lies above every
    other factor's; else the factors whose intervals reach it ('not resolved: A, B'). With few
    samples or an output that is nearly constant the intervals are wide and nothing is resolved.

    Parameters
    ----------
    names : sequence of str
        The factors, in the order of the indices.
    total : array of float
        The total indices S_Ti.
    total_ci : array of shape (d, 2)
        Their 95 % intervals.
    """
    total = np.asarray(total, dtype=float)
    if not np.any(total > 0):
        return 'none (no total index above 0)'
    k = int(np.nanargmax(total))
    ci = np.asarray(total_ci, dtype=float)
    tied = [names[i] for i in range(len(names)) if i != k and ci[i, 1] > ci[k, 0]]
    if not tied:
        return names[k]
    return 'not resolved: ' + ', '.join([names[k]] + tied)


def _sobol_lines(cfg, rows) -> list[str]:
    lines = []
    for m in cfg.modes:
        idx = sobol_indices(cfg, rows, m)
        if idx is None:
            continue
        if not lines:
            lines = [f'Sobol indices over the joint space ({2 ** cfg.sobol_m} base samples, Saltelli scheme, one seed '
                     'per sample row; 95 % bootstrap intervals). Output: failure (0/1) and PRMSE capped at the cap.',
                     '', '| controller | output | ' + ' | '.join(f'{a.name} S1 / ST [ST 95 %]' for a in cfg.axes) +
                     ' | most sensitive to |', '|' + '---|' * (len(cfg.axes) + 3)]
        for out, ind in idx.items():
            if not ind.variance > 0:
                lines.append(f'| {m.upper()} | {out} | ' + ' | '.join('-' for _ in cfg.axes) + ' | no variance |')
                continue
            cells = [f'{_v(s1)} / {_v(st)} [{_v(ci[0])}, {_v(ci[1])}]'
                     for s1, st, ci in zip(ind.first, ind.total, ind.total_ci)]
            top = most_sensitive([a.name for a in cfg.axes], ind.total, ind.total_ci)
            lines.append(f'| {m.upper()} | {out} | ' + ' | '.join(cells) + f' | {top} |')
    return lines + [''] if lines else []


def _slice_lines(cfg, stats) -> list[str]:
    lines = []
    for a, b in cfg.slices:
        for m in cfg.modes:
            g = slice_grid(cfg, stats, a, b, m)
            s = g['survival']
            flown = s[~(s != s)]
            if flown.size:
                lines.append(f'- {m.upper()}, {a} x {b}: survival >= 1/2 at {int((flown >= 0.5).sum())} of '
                             f'{flown.size} grid points.')
    return (['2-D slices (the other axes nominal):', ''] + lines + ['']) if lines else []


def report_lines(folder: Path, figures: list[str] | None = None) -> list[str]:
    """The section's Markdown lines from ``folder/envelope.csv`` and ``folder/envelope.json``;
    ``figures``: paths (relative to the document that includes the lines) to list under it."""
    cfg, rows = load(folder)
    stats = probe_stats(cfg, rows)
    bounds = boundaries(cfg, stats)
    verdict = verdicts(bounds)
    lines = _intro(cfg) + _nominal_lines(cfg, stats) + ['Boundaries per axis (estimate [95 % interval], axis values):',
                                                         ''] + _boundary_table(cfg, bounds, verdict)
    lines += _claim_lines(verdict) + _slice_lines(cfg, stats) + _sobol_lines(cfg, rows)
    if figures:
        lines += ['Figures: ' + ', '.join(f'[{Path(f).stem}]({f})' for f in figures) + '.', '']
    return lines


def _num(x):
    return x if x is None or math.isfinite(x) else ('inf' if x > 0 else '-inf')


def summary_json(folder: Path) -> str:
    """Every boundary (its probes, estimate and interval in axis values) and every verdict."""
    cfg, rows = load(folder)
    bounds = boundaries(cfg, probe_stats(cfg, rows))
    out = {'failure': cfg.failure.as_dict(), 'boundaries': [
        {'axis': b.axis, 'direction': b.direction, 'mode': b.mode, 'nominal': b.nominal, 'end': b.end,
         'estimate': _num(b.estimate), 'low': _num(b.interval[0]), 'high': _num(b.interval[1]),
         'probes': [{'value': v, 'survived': k, 'n': n} for v, k, n in b.points]} for b in bounds],
        'verdicts': [dict(axis=a, direction=d, **v) for (a, d), v in verdicts(bounds).items()]}
    return json.dumps(out, indent=1) + '\n'


def write_summary(folder: Path, out: Path | None = None, figures: bool = True) -> tuple[str, list[Path]]:
    """Write ``envelope.md``, ``envelope_summary.json`` and ``figures/`` of the envelope in
    ``folder`` into ``out`` (default: ``folder``; another folder also gets copies of
    ``envelope.csv`` and ``envelope.json``, the files the section is computed from).
    Returns (the section's text, the figure files)."""
    folder = Path(folder)
    out = Path(out) if out is not None else folder
    out.mkdir(parents=True, exist_ok=True)
    if out.resolve() != folder.resolve():
        for name in (CSV_NAME, META_NAME):
            shutil.copyfile(folder / name, out / name)
    files = []
    if figures:
        from quad_psmc.envelope.figures import plot_all   # matplotlib only when plotting
        cfg, rows = load(folder)
        files = plot_all(cfg, rows, out / 'figures')
    text = '\n'.join(report_lines(folder, [str(f.relative_to(out)) for f in files])).rstrip('\n') + '\n'
    (out / 'envelope.md').write_text(text)
    (out / 'envelope_summary.json').write_text(summary_json(folder))
    return text, files

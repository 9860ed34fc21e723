"""REPORT.md of a study (pure: runs and verdicts in, Markdown lines out).

Sections: how the runs were made, the verdict classes, one overview row per claim, a table per
gain set with the numbers that decide each claim, the wind claims at every force gain, the
verdicts that changed since the previous report, Table 3 beside the paper's, rescues and
fallbacks, attitude error against one reference, chattering, and the figures. Other studies add
sections of their own (``extra``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quad_psmc.analysis.claims import CONTROLLERS, PAPER_COUNTERPART, SCENARIOS, controller_of, diverged
from quad_psmc.analysis.evaluation import DEFAULT_GAIN, ClaimVerdict, force_gain, number_text, value_text
from quad_psmc.analysis.metrics import INPUTS, CHATTER_HZ
from quad_psmc.analysis.verdicts import VERDICTS

#: Table 3 of the paper (straight line; IBC and SMC from its ref. [28]), read per controller as
#: four rows (u1..u4) of CSE and CEE and one value of average time, PRMSE and ARMSE
PAPER_TABLE3 = {
    'table3_line': {
        'IBC': {'cse': [4.5407e+04, 0.0021, 0.0069, 4.7647e-04],
                'cee': [2.2729e-04, 8.9765e-05, 2.3942e-04, 5.6564e-08],
                'time_ms': 0.8528, 'prmse_cm': 0.0051, 'armse_deg': 0.0718},
        'SMC': {'cse': [4.5407e+04, 0.0074, 0.0457, 5.2894e-04],
                'cee': [2.3160e-04, 9.2390e-04, 0.0022, 5.7366e-08],
                'time_ms': 0.6636, 'prmse_cm': 0.0151, 'armse_deg': 0.0459},
        'NMPC': {'cse': [4.5407e+04, 4.4816e-04, 5.7965e-04, 4.7172e-04],
                 'cee': [2.1768e-04, 1.4897e-05, 1.5780e-05, 5.5041e-08],
                 'time_ms': 16.0, 'prmse_cm': 0.0584, 'armse_deg': 0.0047},
    },
    'table3_line_wind': {
        'IBC': {'cse': [6.0236e+04, 13.2886, 8.1007, 3.3047], 'cee': [2.9813, 1.1165, 0.6525, 0.0016],
                'time_ms': 1.6, 'prmse_cm': 0.8133, 'armse_deg': 1.9414},
        'SMC': {'cse': [6.0241e+04, 30.8017, 21.1184, 3.3084], 'cee': [7.9003, 5.1253, 3.8687, 0.0021],
                'time_ms': 1.5, 'prmse_cm': 0.1470, 'armse_deg': 0.4943},
        'NMPC': {'cse': [6.0191e+04, 0.8102, 0.8088, 3.2275], 'cee': [0.2527, 9.6626e-04, 0.0010, 0.0008],
                 'time_ms': 26.7, 'prmse_cm': 4.6709, 'armse_deg': 1.6334},
    },
}


def _f(v, digits: int = 3) -> str:
    return value_text(v) if digits == 3 else ('-' if v is None else f'{v:.{digits}g}')


def verdict_classes() -> list[str]:
    lines = ['| verdict | meaning |', '|---|---|']
    return lines + [f'| *{k}* | {v} |' for k, v in VERDICTS.items()]


def overview(table: dict[str, list[ClaimVerdict]]) -> list[str]:
    """One row per claim: the paper's sentence, whom it compares, the verdict per gain set."""
    gsets = list(table)
    lines = ['| # | claim | the paper (section) | compares | ' + ' | '.join(f'`{g}`' for g in gsets) + ' |',
             '|---|---|---|---|' + '---|' * len(gsets)]
    for i, v in enumerate(table[gsets[0]]):
        c = v.claim
        who = ', '.join(x.upper() for x in c.controllers) + (f' (beside: {", ".join(x.upper() for x in c.beside)})'
                                                              if c.beside else '')
        tag = f' ({c.basis})' if c.basis else ''
        cells = ' | '.join(f'**{table[g][i].verdict}**{tag if table[g][i].verdict == "holds" else ""}' for g in gsets)
        lines.append(f'| {c.number} | {c.text} | "{c.paper}" ({c.section}) | {who} | {cells} |')
    return lines


def claim_table(verdicts: list[ClaimVerdict]) -> list[str]:
    lines = ['| # | claim | statistic | median [95 % CI] (independent runs) | criterion | verdict | beside (medians) '
             '| caveats |', '|---|---|---|---|---|---|---|---|']
    for v in verdicts:
        c, d = v.claim, v.decision
        beside = '; '.join(f'{k} {value_text(x)}' for k, x in d.beside.items())
        lines.append(f'| {c.number} | {c.text} | {c.statistic} | {number_text(d, c.criterion.unit)} | '
                     f'{c.criterion.text()} | **{d.verdict}** | {beside} | {"; ".join(d.caveats)} |')
    return lines


def sensitivity(verdicts: list[ClaimVerdict]) -> list[str]:
    """The wind claims at every force gain flown."""
    wind = [v for v in verdicts if v.by_wind_gain]
    if not wind:
        return []
    gains = sorted({g for v in wind for g in v.by_wind_gain})
    lines = ['| # | claim | ' + ' | '.join(f'{g:g} N s/m' for g in gains) + ' | the same at every gain |',
             '|---|---|' + '---|' * (len(gains) + 1)]
    for v in wind:
        ds = [v.by_wind_gain.get(g) for g in gains]
        cells = [f'{d.verdict} ({value_text(d.median)}, n = {d.n_runs})' if d else 'not run' for d in ds]
        got = {d.verdict for d in ds if d}
        same = f'{next(iter(got))} at every gain' if len(got) == 1 and None not in ds else 'no: depends on the gain'
        lines.append(f'| {v.claim.number} | {v.claim.text} | ' + ' | '.join(cells) + f' | {same} |')
    return lines


def changes(previous: dict, table: dict[str, list[ClaimVerdict]]) -> list[str]:
    """Every verdict that differs from ``previous`` (an earlier verdicts.json), with both numbers."""
    out = []
    for g, vs in table.items():
        old = {r.get('id'): r for r in previous.get(g) or [] if isinstance(r, dict)}
        for v in vs:
            o = old.get(v.claim.id)
            if o is None:
                out.append(f'- `{g}` claim {v.claim.number} ({v.claim.text}): new, **{v.verdict}**.')
            elif o.get('verdict') != v.verdict:
                out.append(f"- `{g}` claim {v.claim.number} ({v.claim.text}): **{o.get('verdict')}** "
                           f"({value_text(o.get('median'))}, criterion {o.get('criterion', '-')}) -> **{v.verdict}** "
                           f'({number_text(v.decision)}, criterion {v.claim.criterion.text()}).')
    return out or ['None.']


def _runs_of(runs, scenario, controller, gain_set):
    return [m for m in runs if m.get('scenario') == scenario and controller_of(m) == controller
            and m.get('gain_set') == gain_set and force_gain(m) == DEFAULT_GAIN]


def _median(ms, get):
    vals = [get(m) for m in ms]
    vals = [float(x) for x in vals if isinstance(x, (int, float)) and math.isfinite(x)]
    return float(np.median(vals)) if vals else None


def table3(runs, gain_set: str) -> list[str]:
    """Table 3 layout, medians over the seeds; the paper's numbers beside ours."""
    lines = []
    for scen, title in (('table3_line', 'without disturbances'), ('table3_line_wind', 'with disturbances')):
        lines += [f'**{title}** (`{scen}`, gains `{gain_set}`, medians over the seeds)', '',
                  '| controller | input | CSE | paper | CEE | paper | mean time ms | paper | PRMSE cm | paper '
                  '| ARMSE deg | paper |', '|---|---|---|---|---|---|---|---|---|---|---|---|']
        for ctrl in CONTROLLERS:
            ms = _runs_of(runs, scen, ctrl, gain_set)
            if not ms:
                continue
            p = PAPER_TABLE3[scen].get(PAPER_COUNTERPART.get(ctrl, ''))
            name = ctrl + (f' (paper: {PAPER_COUNTERPART[ctrl]})' if p else '') + \
                (f' ({sum(map(diverged, ms))} of {len(ms)} diverged)' if any(map(diverged, ms)) else '')
            scal = [(_median(ms, lambda m: (m.get('compute_time_ms') or {}).get('mean')), 'time_ms'),
                    (_median(ms, lambda m: m.get('prmse_cm')), 'prmse_cm'),
                    (_median(ms, lambda m: m.get('armse_deg')), 'armse_deg')]
            for j in range(4):
                row = [name if j == 0 else '', INPUTS[j]]
                for key in ('cse', 'cee'):
                    row += [_f(_median(ms, lambda m, k=key, j=j: (m.get(k) or [None] * 4)[j])),
                            _f(p[key][j]) if p else '-']
                for val, key in scal:
                    row += [_f(val), _f(p[key]) if p else '-'] if j == 0 else ['', '']
                lines.append('| ' + ' | '.join(row) + ' |')
        lines.append('')
    return lines


def _group(runs):
    g = {}
    for m in runs:
        g.setdefault((m.get('scenario'), controller_of(m), m.get('gain_set'), force_gain(m)), []).append(m)
    return sorted(g.items(), key=lambda kv: tuple(map(str, kv[0])))


def rescues(runs) -> list[str]:
    lines = ['| scenario | controller | gains | force gain | runs | diverged | runs with rescues | rescue steps '
             '| fallback steps | safe holds |', '|---|---|---|---|---|---|---|---|---|---|']
    for (s, c, g, fg), ms in _group(runs):
        n = lambda k, ms=ms: sum(int(m.get(k) or 0) for m in ms)  # noqa: E731
        if c not in ('nmpc', 'psmc') and not (n('rescues') or n('fallback_steps') or n('safe_holds')):
            continue
        lines.append(f'| {s} | {c} | {g} | {fg:g} | {len(ms)} | {sum(map(diverged, ms))} '
                     f"| {sum((m.get('rescues') or 0) > 0 for m in ms)} | {n('rescues')} | {n('fallback_steps')} "
                     f"| {n('safe_holds')} |")
    return lines


def attitude(runs) -> list[str]:
    lines = ['| scenario | controller | gains | ARMSE common ref. deg | ARMSE own ref. deg | PRMSE cm | runs |',
             '|---|---|---|---|---|---|---|']
    for (s, c, g, fg), ms in _group(runs):
        if fg != DEFAULT_GAIN:
            continue
        ok = [m for m in ms if not diverged(m)]
        med = [_f(_median(ok, lambda m, k=k: m.get(k))) for k in ('armse_common_deg', 'armse_deg', 'prmse_cm')]
        lines.append(f"| {s} | {c} | {g} | {' | '.join(med)} | {len(ms)} |")
    return lines


def chattering(runs) -> list[str]:
    """Share of each input's power above CHATTER_HZ, median over the seeds, over the whole run and
    during each disturbance window."""
    lines = [f'| scenario | controller | gains | window | share of power above {CHATTER_HZ:g} Hz: '
             + ', '.join(INPUTS) + ' |', '|---|---|---|---|---|']
    for (s, c, g, fg), ms in _group(runs):
        if fg != DEFAULT_GAIN or s not in SCENARIOS[:3]:
            continue
        for w in (None, 'wind', 'mass_variation'):
            vals = [_median(ms, lambda m, j=j, w=w: _share(m, w, j)) for j in range(4)]
            if any(v is not None for v in vals):
                lines.append(f"| {s} | {c} | {g} | {w or 'whole run'} | " + ', '.join(_f(v) for v in vals) + ' |')
    return lines


def _share(m: dict, window: str | None, j: int):
    ph = m if window is None else ((m.get('phases') or {}).get(window) or {})
    return (ph.get('chatter_share') or [None] * 4)[j]


def figures(files: dict) -> list[str]:
    lines = []
    for (scen, g), fs in files.items():
        lines += [f'### {scen}, gains `{g}`', ''] + [f'![{Path(f).stem}]({f})' for f in fs] + ['']
    return lines


def document(meta: dict, runs, table: dict, previous: dict | None, figure_files: dict,
             tuning: list[str], extra=()) -> str:
    """The whole REPORT.md. ``meta``: title, command, notes; ``extra``: (title, lines) sections."""
    gsets = list(table)
    L = [f"# {meta.get('title', 'The study')}", '', meta.get('summary', ''), '']
    L += [f'- {n}' for n in meta.get('notes', ())] + ['']
    L += ['## How to read the verdicts', '', 'Each claim is one statistic over one evaluation instance\'s runs (a '
          'seed), with its criterion. Over several independent runs the number is the median with a 95 % '
          'percentile-bootstrap interval (10000 resamples, seed 0); over one run (a scenario without a random '
          'element, or a one-seed study) it is that run\'s value, with no interval. Comparisons are ratios with an '
          'equivalence margin of +/-5 %. A diverged run counts as the worst value ("diverged").', '']
    L += verdict_classes() + ['']
    L += ['## The claims at a glance', ''] + overview(table) + ['']
    for g in gsets:
        counts = {k: sum(v.verdict == k for v in table[g]) for k in VERDICTS}
        L += [f'## Gain set `{g}`', '', ', '.join(f'{n} {k}' for k, n in counts.items() if n), '']
        L += claim_table(table[g]) + ['']
        sens = sensitivity(table[g])
        if sens:
            L += [f'### `{g}`: the wind claims at every wind force gain', '', 'The scenarios use '
                  f'{DEFAULT_GAIN:g} N s/m, chosen so that NMPC deviates by decimetres (claim 3 is calibrated).', '']
            L += sens + ['']
    if previous is not None:
        L += ['## Verdicts changed since the previous report', ''] + changes(previous, table) + ['']
    L += ['## Table 3 beside the paper', '', 'Our SMC and IBC stand beside the paper\'s (its ref. [28]), DSMC '
          'beside its SMC; PSMC is not in Table 3.', '']
    for g in gsets:
        L += table3(runs, g)
    for title, lines in extra:
        L += [f'## {title}', ''] + list(lines) + ['']
    if tuning:
        L += ['## Tuning', ''] + tuning + ['']
    L += ['## Rescues and solver fallbacks', '', 'A rescue is a step the saturated DSMC flew because the MPC was '
          'handed a state outside its domain; a fallback step is one where the MPC used its shifted plan or its own '
          'DSMC.', ''] + rescues(runs) + ['']
    L += ['## Attitude error against one reference', '', 'ARMSE (eq. 31) against the attitude the reference '
          'trajectory\'s flatness map gives, the same for every controller, beside the ARMSE against each '
          'controller\'s own attitude reference (medians over the runs that did not diverge).', '']
    L += attitude(runs) + ['']
    L += ['## Chattering', '', f'The share of each input\'s power (variance about a linear trend, Hann-windowed '
          f'periodogram) at frequencies above {CHATTER_HZ:g} Hz: 0 for a smooth input, about 0.8 for white noise '
          'at 100 Hz. CEE (eq. 29) grows with any fast change; this share grows only with oscillation.', '']
    L += chattering(runs) + ['']
    if figure_files:
        L += ['## Figures', '', 'One seed per scenario and gain set, every controller overlaid, disturbance windows '
              'shaded, eq. 28 bounds dashed on the inputs.', ''] + figures(figure_files)
    return '\n'.join(L).rstrip('\n') + '\n'

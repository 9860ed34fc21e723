"""The study report over seeds (issue 13): verdicts per gain set with bootstrap intervals, their
sensitivity to the wind force gain, rescues and fallbacks per run, ARMSE against the common
flatness reference beside the controller's own, PSMC's terminal-band activity, the tuning record
and convergence figures, and the verdicts that changed from the one-seed report.

Input: campaign folders (``runs/*/metrics.json``, as the campaign engine writes them); pure
otherwise (files in, Markdown out).
"""
from __future__ import annotations

import json
import math
import numbers
import re
from pathlib import Path

import numpy as np

from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.claims import SEED_CLAIMS, SeedVerdict, controller_of, decide, index_runs
from quad_psmc.core.disturbances import DEFAULT_FORCE_GAIN

WIND_GAINS = (0.05, 0.1, 0.2, 0.4)
GAIN_SET_ORDER = ('tuned', 'hand', 'paper')
WIND_SCENARIOS = ('case2_square_wind', 'table3_line_wind')
DEFAULT_GAIN = float(np.atleast_1d(DEFAULT_FORCE_GAIN)[0])


def _f(v, digits=3) -> str:
    """fmt_sig, with the divergence sentinel of the metrics (>= 1e12) named as such."""
    if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v) and abs(v) >= 1e12:
        return 'diverged' if v > 0 else '-diverged'
    return fmt_sig(v, digits, strip=True, nonfinite='-')


def force_gain_of(overrides: str) -> float:
    m = re.search(r'wind\.force_gain=\[?([0-9.eE+-]+)', overrides or '')
    return float(m.group(1)) if m else DEFAULT_GAIN


def load_runs(folders) -> list[dict]:
    """Every run's metrics of the campaign folders, with ``force_gain``, ``overrides`` and the
    campaign status beside them."""
    runs = []
    for d in folders:
        for f in sorted(Path(d).glob('runs/*/metrics.json')):
            m = json.loads(f.read_text())
            camp = m.get('campaign') or {}
            m['overrides'] = camp.get('overrides', '')
            m['force_gain'] = force_gain_of(m['overrides'])
            m['campaign_status'] = camp.get('status', 'finished')
            m['folder'] = str(d)
            runs.append(m)
    return runs


def gain_sets_of(runs) -> list[str]:
    present = list(dict.fromkeys(m.get('gain_set') for m in runs))
    return [g for g in GAIN_SET_ORDER if g in present] + [g for g in present if g not in GAIN_SET_ORDER]


def seeds_of(runs) -> list[int]:
    return sorted({int(m.get('seed', 0)) for m in runs})


def verdict_table(vs: list[SeedVerdict]) -> list[str]:
    lines = ['| # | claim | statistic over the seeds | median [95 % CI] (seeds) | criterion | verdict | caveats |',
             '|---|---|---|---|---|---|---|']
    for v in vs:
        ci = f'{_f(v.median)} [{_f(v.lo)}, {_f(v.hi)}] ({v.n})' if v.n else '-'
        cav = '; '.join(v.caveats) or ''
        lines.append(f'| {v.number} | {v.claim} | {v.statistic} | {ci} | {v.criterion} | **{v.verdict}** | {cav} |')
    return lines


def verdicts(runs, gain_set: str, seeds) -> list[SeedVerdict]:
    """Every seed claim of ``gain_set`` on the runs at the scenarios' own wind force gain."""
    index = index_runs([m for m in runs if m['force_gain'] == DEFAULT_GAIN])
    return [decide(c, index, gain_set, seeds) for c in sorted(SEED_CLAIMS, key=lambda c: c.number)]


def sensitivity_table(runs, gain_set: str, seeds, gains=WIND_GAINS) -> list[str]:
    wind_claims = [c for c in sorted(SEED_CLAIMS, key=lambda c: c.number) if c.wind]
    head = ['#', 'claim'] + [f'{g:g} N s/m' for g in gains] + ['the same at every gain']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for c in wind_claims:
        cells, verdicts_ = [], []
        for g in gains:
            sel = [m for m in runs if m['force_gain'] == g or m.get('scenario') not in WIND_SCENARIOS]
            v = decide(c, index_runs(sel), gain_set, seeds, n_boot=4000)
            verdicts_.append(v.verdict)
            cells.append(f'{v.verdict} ({_f(v.median)}, n={v.n})' if v.n else 'not run')
        run = [x for x in verdicts_ if x != 'not tested']
        same = (run[0] + ' at every gain') if run and len(run) == len(gains) and len(set(run)) == 1 else \
            ('not run at every gain' if len(run) < len(gains) else 'no: depends on the gain')
        name = c.claim + (' *(calibrated, not tested)*' if c.number == 3 else '')
        lines.append(f'| {c.number} | {name} | ' + ' | '.join(cells) + f' | {same} |')
    return lines


def _group(runs):
    g = {}
    for m in runs:
        g.setdefault((m.get('scenario'), controller_of(m), m.get('gain_set'), m['force_gain']), []).append(m)
    return g


def rescue_table(runs) -> tuple[list[str], list[str]]:
    lines = ['| scenario | controller | gains | force gain | runs | diverged | runs with rescues | rescue steps '
             '| fallback steps | safe holds |', '|---|---|---|---|---|---|---|---|---|---|']
    flagged = []
    for (s, c, g, fg), ms in sorted(_group(runs).items(), key=lambda kv: tuple(map(str, kv[0]))):
        resc = [m for m in ms if (m.get('rescues') or 0) > 0]
        flagged += [f"{s}/{c}/{g}/seed {m.get('seed')} ({m.get('rescues')} steps)" for m in resc]
        if c not in ('nmpc', 'psmc') and not resc and not any(m.get('fallback_steps') or m.get('safe_holds')
                                                              for m in ms):
            continue      # a law without a rescue and nothing to report
        lines.append(f"| {s} | {c} | {g} | {fg:g} | {len(ms)} | {sum(m['campaign_status'] == 'diverged' for m in ms)} "
                     f"| {len(resc)} | {sum(int(m.get('rescues') or 0) for m in ms)} "
                     f"| {sum(int(m.get('fallback_steps') or 0) for m in ms)} "
                     f"| {sum(int(m.get('safe_holds') or 0) for m in ms)} |")
    return lines, flagged


def _median(ms, key):
    v = [m[key] for m in ms if isinstance(m.get(key), (int, float))]
    return float(np.median(v)) if v else None


def armse_table(runs) -> list[str]:
    lines = ['| scenario | controller | gains | ARMSE common ref. deg, median | ARMSE own ref. deg, median | '
             'PRMSE cm, median | runs (with rescues) |', '|---|---|---|---|---|---|---|']
    for (s, c, g, fg), ms in sorted(_group(runs).items(), key=lambda kv: tuple(map(str, kv[0]))):
        if fg != DEFAULT_GAIN:
            continue
        fin = [m for m in ms if m['campaign_status'] == 'finished']
        nres = sum((m.get('rescues') or 0) > 0 for m in ms)
        flag = f' ({nres} rescued)' if nres else ''
        lines.append(f'| {s} | {c} | {g} | {_f(_median(fin, "armse_common_deg"))} | {_f(_median(fin, "armse_deg"))} '
                     f'| {_f(_median(fin, "prmse_cm"))} | {len(ms)}{flag} |')
    return lines


def band_table(runs) -> list[str]:
    lines = ['| scenario | gains | terminal band active, share of PSMC steps (median over seeds) | runs |',
             '|---|---|---|---|']
    for (s, c, g, fg), ms in sorted(_group(runs).items(), key=lambda kv: tuple(map(str, kv[0]))):
        if c != 'psmc':
            continue
        sh = [m['terminal_band_share'] for m in ms if 'terminal_band_share' in m]
        lines.append(f'| {s} (force gain {fg:g}) | {g} | {_f(float(np.median(sh))) if sh else "-"} | {len(ms)} |')
    return lines


def old_verdicts(text: str) -> dict:
    """{gain set: {claim number: verdict}} of a one-seed REPORT.md's claim tables."""
    out, g = {}, None
    in_claims = False
    for line in text.splitlines():
        if line.startswith('## '):
            in_claims = line.strip() == '## Claims'
        m = re.match(r'### Gain set `(\w+)`', line)
        if m and in_claims:
            g = m.group(1)
            out[g] = {}
            continue
        m = re.match(r'\| (\d+) \| .*? \| \*\*(.+?)\*\* \|', line)
        if m and in_claims and g:
            out[g][int(m.group(1))] = m.group(2)
    return out


def changes(old: dict, new: dict, mapping) -> list[str]:
    """Lines for every verdict that differs: ``mapping`` = [(old gain set, new gain set), ...]."""
    lines = []
    for og, ng in mapping:
        for num, ov in sorted((old.get(og) or {}).items()):
            nv = {v.number: v for v in new.get(ng) or []}.get(num)
            if nv is not None and nv.verdict != ov:
                lines.append(f'- claim {num} ({nv.claim}), one-seed `{og}` **{ov}** -> `{ng}` over {nv.n} seeds '
                             f'**{nv.verdict}**: median {_f(nv.median)} [{_f(nv.lo)}, {_f(nv.hi)}] vs criterion '
                             f'{nv.criterion}' + (f' ({"; ".join(nv.caveats)})' if nv.caveats else '') + '.')
    return lines


def tuning_lines(records: dict, fig_rel: str | None) -> list[str]:
    if not records:
        return ['No tuning record (config/controllers/tuning/*.json): the `tuned` set is the hand set.']
    r0 = next(iter(records.values()))
    tr = '; '.join(f"{t['scenario']} [0, {t['duration_s']:g}] s"
                   + ''.join(f' {k}={v}' for k, v in (t.get('overrides') or {}).items())
                   + f" seeds {','.join(map(str, t['seeds']))}" for t in r0['training'])
    lines = [f"Objective (identical for every mode; docs/tuning.md): {r0['objective']}.", '',
             f'Training set: {tr}.', '',
             '| mode | trials | TPE seed | best objective (trial) | hand set\'s | paper set\'s | wall s | code |',
             '|---|---|---|---|---|---|---|---|']
    for mode, r in records.items():
        o = r.get('objective_of') or {}
        lines.append(f"| {mode} | {r['trials']} | {r['sampler']['seed']} | {_f(r['best_objective'], 4)} "
                     f"({r['best_trial']}) | {_f(o.get('hand'), 4)} | {_f(o.get('paper'), 4)} | {r['wall_s']} "
                     f"| {r['code_revision']} |")
    if len({r['trials'] for r in records.values()}) > 1:
        lines += ['', '**The modes did not get the same budget** (see the table).']
    if fig_rel:
        lines += ['', f'![best objective vs trial]({fig_rel})']
    return lines


def diverged_trials_lines(trials: dict, threshold: float) -> list[str]:
    """Per mode and training scenario: how many trials diverged there (their scenario cost is at least
    the divergence penalty), so a reader sees whether any point tried survives, e.g., case 3."""
    if not trials:
        return []
    scen = list(dict.fromkeys(s for ts in trials.values() for t in ts for s in t['per_scenario']))
    lines = ['Training runs that diverged, per mode: trials (of the budget) whose run diverged in each training '
             'scenario (hand = trial 0, paper = trial 1).', '',
             '| mode | ' + ' | '.join(scen) + ' |', '|---|' + '---|' * len(scen)]
    for mode, ts in trials.items():
        cells = []
        for s in scen:
            bad = [t['number'] for t in ts if t['per_scenario'].get(s, 0.0) >= threshold]
            cells.append(f"{len(bad)} of {len(ts)}" + (f" ({', '.join(map(str, bad))})" if bad else ''))
        lines.append(f'| {mode} | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def build(runs, records: dict, old_text: str | None, fig_rel: str | None, notes=(), trials=None,
          diverged_cost: float = math.inf) -> tuple[str, dict]:
    """(REPORT.md text, {gain set: [SeedVerdict]})."""
    seeds = seeds_of(runs)
    gsets = gain_sets_of(runs)
    revs = sorted({str(m.get('campaign', {}).get('code_revision', '?')) for m in runs})
    L = ['# The study over seeds (issue 13)', '',
         'Generated by `quad_psmc.cli.study_report` from campaign folders (`runs/*/metrics.json` of the campaign '
         'engine, in-process runs measured by the analyser\'s own functions). Every verdict is a statistic over the '
         'evaluation seeds: the median with a 95 % percentile-bootstrap interval (analysis.bootstrap.bootstrap_ci, '
         '10000 resamples, seed 0); *holds* when the whole interval meets the criterion, *does not hold* when none '
         'of it does, *inconclusive* when it straddles the criterion. Claims and criteria: analysis/claims.py '
         '(SEED_CLAIMS). A diverged run counts as an extreme value (shown as "diverged").', '',
         f"Runs: {len(runs)}; gain sets {', '.join(gsets)}; evaluation seeds {', '.join(map(str, seeds))}; "
         f"wind force gains {', '.join(f'{g:g}' for g in sorted({m['force_gain'] for m in runs}))} N s/m; code "
         f"{', '.join(revs)}.", '']
    L += [f'- {n}' for n in notes] + ([''] if notes else [])
    L += ['## Tuning', ''] + tuning_lines(records, fig_rel) + ['']
    L += diverged_trials_lines(trials or {}, diverged_cost)
    table = {}
    L += ['## Verdicts', '']
    for g in gsets:
        table[g] = verdicts(runs, g, seeds)
        counts = {k: sum(v.verdict == k for v in table[g]) for k in ('holds', 'does not hold', 'inconclusive',
                                                                       'not tested')}
        L += [f'### Gain set `{g}`', '', ', '.join(f'{v} {k}' for k, v in counts.items()), '']
        L += verdict_table(table[g]) + ['']
    L += ['## Sensitivity to the wind coupling', '',
          'The wind claims decided again at each wind force gain (N s/m; the scenarios use '
          f'{DEFAULT_GAIN:g}, chosen so that NMPC deviates by decimetres: claim 3 is calibrated, not tested).', '']
    for g in [g for g in gsets if any(m.get('gain_set') == g and m['force_gain'] != DEFAULT_GAIN for m in runs)]:
        L += [f'### Gain set `{g}`', ''] + sensitivity_table(runs, g, seeds) + ['']
    rt, flagged = rescue_table(runs)
    L += ['## Rescues and solver fallbacks', '', 'Per (scenario, controller, gain set, force gain), MPC rows and any '
          'other row with something to report: a rescue is a '
          'step the controller node gave to the saturated DSMC (hand set) because the MPC was handed a state '
          'outside its domain; a fallback step is one where the MPC used its shifted plan or its own DSMC.', ''] + rt
    L += ['', 'Runs with rescues (their numbers appear flagged in the verdicts\' caveats): '
          + ('; '.join(flagged) if flagged else 'none') + '.', '']
    L += ['## Attitude error against one reference', '', 'ARMSE (eq. 31) against the attitude the reference '
          'trajectory\'s flatness map gives (roll, pitch from its acceleration, the reference yaw), the same for '
          'every controller, beside the ARMSE against each controller\'s own published attitude reference '
          '(DSMC/SMC/IBC: their commanded angles; NMPC/PSMC: the flatness feed-forward). Default force gain only.',
          ''] + armse_table(runs) + ['']
    L += ['## PSMC terminal band', ''] + band_table(runs) + ['']
    if old_text:
        old = old_verdicts(old_text)
        mapping = [(og, ng) for og, ng in (('tuned', 'hand'), ('tuned', 'tuned'), ('paper', 'paper'))
                   if og in old and ng in table]
        ch = changes(old, table, mapping)
        L += ['## Verdicts changed from the one-seed report', '',
              'The one-seed report (REPORT-one-seed.md) had `tuned` = today\'s `hand` values; compared: '
              + ', '.join(f'`{a}` -> `{b}`' for a, b in mapping) + '.', ''] + (ch or ['None.']) + ['']
    return '\n'.join(L) + '\n', table

"""The paper's study from bags: Table 3, the figures, and its qualitative claims checked against
this run's numbers (``scripts/reproduce_paper.sh`` drives it).

The claims logic is pure: :func:`evaluate_claims` takes metrics dicts (as ``analyze`` produces
them, with ``scenario``, ``mode``, ``gain_set``, ``saturate`` and the disturbance ``phases``) and
returns one verdict per claim with the numbers that decide it. Everything that reads bags or
writes files is in :func:`build`.

``python -m quad_psmc.cli.report build RUNS --out DIR``        analyse RUNS/index.tsv's runs, write DIR/REPORT.md
``python -m quad_psmc.cli.report derive-scenario NAME --out F``  a scenario copy (--quick, --saturate)
``python -m quad_psmc.cli.report watch BAGDIR --total S --pid P``  progress of a run being recorded
"""
from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import yaml

from quad_psmc.analysis.analyze import load_run, strict_row
from quad_psmc.analysis.claims import (
    CONTROLLERS,
    DIVERGED_M,
    PAPER_COUNTERPART,
    SCENARIOS,
    _diverged,
    _f,
    _finished,
    _pick,
    _status_note,
    _usable,
    controller_of,
    evaluate_claims,
)
from quad_psmc.analysis.metrics import INPUTS
from quad_psmc.analysis.plots import plot_overviews, plot_runs
from quad_psmc.io.bag_reader import BagError, McapProgress
from quad_psmc.io.bag_repair import storage_files
from quad_psmc.io.config import read_yaml
from quad_psmc.io.scenario import load_scenario, scenario_path

#: scenarios whose report also shows one overview figure per controller (analysis.plots.plot_overview)
OVERVIEW_SCENARIOS = ('case2_square_wind',)

# --- the paper's numbers ---------------------------------------------------------------------------
#: Table 3 of the paper (straight line; IBC and SMC from its ref. [28]). The PDF's table is laid
#: out with merged cells; read per controller as four rows (u1..u4) of CSE and CEE and one value
#: of average time, PRMSE and ARMSE. (The reading is checked by the text: NMPC has the smallest
#: CSE on every input, PRMSE < 0.06 cm and ARMSE < 0.09 deg without disturbances.)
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
# --- tables (pure) ----------------------------------------------------------------------------------
def table3_markdown(runs: list[dict], gain_set: str) -> str:
    """Table 3 layout: per scenario and controller four input rows (CSE, CEE) and the scalars on
    the first; the paper's numbers beside ours where a counterpart exists."""
    lines = []
    for scen, title in (('table3_line', 'without disturbances'), ('table3_line_wind', 'with disturbances')):
        lines += [f'**{title}** (`{scen}`, gains `{gain_set}`)', '',
                  '| controller | input | CSE | CSE paper | CEE | CEE paper | avg time ms | paper | PRMSE cm | paper '
                  '| ARMSE deg | paper |', '|---|---|---|---|---|---|---|---|---|---|---|---|']
        paper = PAPER_TABLE3[scen]
        shown = set()
        for ctrl in CONTROLLERS:
            m = _pick(runs, scen, ctrl, gain_set)
            if not _usable(m):
                continue
            pc = PAPER_COUNTERPART.get(ctrl)
            p = paper.get(pc) if pc else None
            if pc:
                shown.add(pc)
            name = ctrl + (f' (paper: {pc})' if pc else '') + _status_note(m)
            for j in range(4):
                first = j == 0
                t = (m.get('compute_time_ms') or {}).get('mean')
                lines.append('| ' + ' | '.join([
                    name if first else '', INPUTS[j], _f((m.get('cse') or [None] * 4)[j], digits=4),
                    _f(p['cse'][j], digits=5) if p else '—', _f((m.get('cee') or [None] * 4)[j], digits=4),
                    _f(p['cee'][j], digits=5) if p else '—',
                    _f(t) if first else '', (_f(p['time_ms']) if p else '—') if first else '',
                    _f(m.get('prmse_cm'), digits=4) if first else '',
                    (_f(p['prmse_cm']) if p else '—') if first else '',
                    _f(m.get('armse_deg'), digits=4) if first else '',
                    (_f(p['armse_deg']) if p else '—') if first else '']) + ' |')
        for pc in ('IBC', 'SMC', 'NMPC'):
            if pc in shown:
                continue
            p = paper[pc]
            for j in range(4):
                first = j == 0
                lines.append('| ' + ' | '.join([
                    f'{pc} (paper only)' if first else '', INPUTS[j], '—', _f(p['cse'][j], digits=5), '—',
                    _f(p['cee'][j], digits=5), '—' if first else '', _f(p['time_ms']) if first else '',
                    '—' if first else '', _f(p['prmse_cm']) if first else '', '—' if first else '',
                    _f(p['armse_deg']) if first else '']) + ' |')
        lines.append('')
    return '\n'.join(lines)


def summary_markdown(runs: list[dict], gain_set: str) -> str:
    head = ('| scenario | controller | status | PRMSE cm | ARMSE deg | max err m | settle s | max err in window m '
            '| CEE T | CEE tau_x | CEE tau_y | CEE tau_z | cmd over bounds (steps) | t mean ms | t p99 ms '
            '| fallbacks |')
    lines = [head, '|' + '---|' * (head.count('|') - 1)]
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            m = _pick(runs, scen, ctrl, gain_set)
            if m is None:
                continue
            if not _usable(m):
                lines.append(f"| {scen} | {ctrl} | failed: {m.get('error', '?')} |" + ' |' * 13)
                continue
            phases = m.get('phases') or {}
            win = '; '.join(f"{k.split('_')[0]} {_f(v.get('max_position_error_m'))}" for k, v in phases.items()
                            if 'max_position_error_m' in v) or '—'
            cee = m.get('cee') or [None] * 4
            tm = m.get('compute_time_ms') or {}
            bv = (m.get('bound_violations_cmd') or {}).get('any_steps')
            status = m.get('run_status', '—') + (' (diverged)' if _finished(m) and _diverged(m) else '')
            lines.append('| ' + ' | '.join([scen, ctrl, status, _f(m.get('prmse_cm'), digits=4),
                                            _f(m.get('armse_deg'), digits=4), _f(m.get('max_position_error_m')),
                                            _f(m.get('settle_time_s')), win] + [_f(x) for x in cee] +
                                           [str(bv) if bv is not None else '—', _f(tm.get('mean')), _f(tm.get('p99')),
                                            str(m.get('fallbacks', '—'))]) + ' |')
    return '\n'.join(lines)


def claims_markdown(claims: list[dict]) -> str:
    mark = {'holds': '**holds**', 'does not hold': '**does not hold**', 'not tested': 'not tested'}
    lines = ['| # | claim (paper) | verdict | numbers | criterion | figures |', '|---|---|---|---|---|---|']
    for i, c in enumerate(claims, 1):
        figs = ', '.join(f'[{Path(f).stem.split("-")[-1]}]({f})' for f in c['figures']) or '—'
        lines.append(f"| {i} | {c['claim']} ({c['paper']}) | {mark[c['verdict']]} | {c['evidence']} | "
                     f"{c['criterion']} | {figs} |")
    return '\n'.join(lines)


def claim_sentences(claims: list[dict], runs: list[dict] = (), width: int = 100) -> list[str]:
    """One sentence per decided claim (verdicts from :func:`evaluate_claims`, never typed), wrapped
    to ``width``: the claim, where the paper makes it, the verdict and the numbers that decide it.
    A claim decided on fewer runs than it names says so (the scenarios of ``runs``). Claims that
    are 'not tested' are left out."""
    scen = ', '.join(dict.fromkeys(str(m.get('scenario')) for m in runs if m.get('scenario')))
    out = []
    for c in claims:
        if c['verdict'] == 'not tested':
            continue
        scope = f' on the runs made ({scen}; the claim also covers runs not made)' if c.get('not_included') else ' here'
        text = f"{c['claim']} ({c['paper']}): {c['verdict'].upper()}{scope} — {c.get('numbers', c['evidence'])}"
        out += textwrap.wrap(text, width, initial_indent='- ', subsequent_indent='  ')
    return out


def table3_disagreements(runs: list[dict], gain_set: str, factor: float = 3.0) -> list[str]:
    """Table 3 cells where ours and the paper's differ by more than ``factor``."""
    out = []
    for scen in ('table3_line', 'table3_line_wind'):
        for ctrl, pc in PAPER_COUNTERPART.items():
            m = _pick(runs, scen, ctrl, gain_set)
            if not _usable(m):
                continue
            p = PAPER_TABLE3[scen][pc]
            cells = [('PRMSE', m.get('prmse_cm'), p['prmse_cm'], 'cm'),
                     ('ARMSE', m.get('armse_deg'), p['armse_deg'], 'deg'),
                     ('avg time', (m.get('compute_time_ms') or {}).get('mean'), p['time_ms'], 'ms')]
            cells += [(f'CEE {INPUTS[j]}', (m.get('cee') or [None] * 4)[j], p['cee'][j], '') for j in range(4)]
            for name, ours, theirs, unit in cells:
                if ours is None or not math.isfinite(ours) or theirs <= 0:
                    continue
                r = ours / theirs if theirs else math.inf
                if r > factor or r < 1 / factor:
                    out.append(f'{scen}, {ctrl} vs paper {pc}: {name} {_f(ours, unit)} vs {_f(theirs, unit)} '
                               f'({_f(r)} x)')
    return out


# --- scenario copies ----------------------------------------------------------------------------------
QUICK_FACTOR = 0.3


def derived_scenario(raw: dict, quick: bool = False, saturate: bool = False) -> dict:
    """A scenario file's contents shortened for a smoke run (``quick``: duration and disturbance
    windows scaled by QUICK_FACTOR; trajectories unchanged) and/or with DSMC saturation (pure)."""
    s = json.loads(json.dumps(raw))
    if quick:
        q = QUICK_FACTOR
        s['duration'] = round(float(s['duration']) * q, 2)
        w = s.get('wind')
        if isinstance(w, dict) and 't_on' in w and 't_off' in w:
            w['t_on'], w['t_off'] = round(w['t_on'] * q, 2), round(w['t_off'] * q, 2)
            if 'ramp_time' in w:
                w['ramp_time'] = round(min(float(w['ramp_time']), (w['t_off'] - w['t_on']) / 4), 2)
        u = s.get('uncertainty')
        if isinstance(u, dict):
            for k in ('mass_window', 'du_window'):
                if k in u:
                    u[k] = [round(x * q, 2) for x in u[k]]
        s['description'] = f"{s.get('description', '')} [quick: times x{q:g}]".strip()
    if saturate:
        ctrl = s.setdefault('controller', {}) or {}
        s['controller'] = ctrl
        ctrl['dsmc'] = dict(ctrl.get('dsmc') or {}, saturate=True)
        s['description'] = f"{s.get('description', '')} [DSMC with saturation]".strip()
    return s


def write_derived_scenario(name: str, out: Path, quick=False, saturate=False) -> Path:

    raw = read_yaml(scenario_path(name))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(derived_scenario(raw, quick, saturate), sort_keys=False))
    load_scenario(str(out))   # validates; one-line ConfigError otherwise
    return out


# --- building the report (I/O) ----------------------------------------------------------------------
def read_index(runs_dir: Path) -> list[dict]:
    f = runs_dir / 'index.tsv'
    if not f.is_file():
        raise FileNotFoundError(f'{f}: no run index (written by scripts/reproduce_paper.sh)')
    with f.open() as fh:
        return list(csv.DictReader(fh, delimiter='\t'))


def _git_rev(root: Path) -> str:
    try:
        r = subprocess.run(['git', '-C', str(root), 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
                           timeout=5)
        dirty = subprocess.run(['git', '-C', str(root), 'status', '--porcelain', '--untracked-files=no'],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return r.stdout.strip() + (' (with uncommitted changes)' if dirty else '') if r.returncode == 0 else 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def build(runs_dir: Path, out: Path, quick: bool = False, log=print) -> Path:
    """Analyse the runs of ``runs_dir/index.tsv``; write ``out``/REPORT.md, figures/, metrics.json."""
    runs_dir, out = Path(runs_dir), Path(out)
    index = read_index(runs_dir)
    (out / 'figures').mkdir(parents=True, exist_ok=True)
    loaded, metrics = {}, []
    for row in index:
        d = Path(row['run_dir'])
        if not d.is_absolute():
            d = runs_dir / d
        ident = {'scenario': row['scenario'], 'mode': row['mode'], 'gain_set': row['gain_set'],
                 'saturate': row.get('controller') == 'dsmc-sat', 'run': d.name}
        if row['status'] == 'skipped':
            continue
        if not (d / 'bag').exists():
            metrics.append({**ident, 'error': row.get('message') or 'no bag'})
            continue
        try:
            run = load_run(d / 'bag')
        except BagError as exc:
            metrics.append({**ident, 'error': str(exc)})
            continue
        m = run.metrics
        m.setdefault('gain_set', row['gain_set'])
        m['run'] = d.name
        m['wall_s'] = float(row['wall_s']) if row.get('wall_s') else None
        m['exit_status'] = int(row['exit_status']) if row.get('exit_status', '').strip().lstrip('-').isdigit() else None
        loaded[(m.get('scenario'), m.get('gain_set'), controller_of(m))] = run
        metrics.append(m)
    gain_sets = list(dict.fromkeys(r['gain_set'] for r in index if r['status'] != 'skipped'))
    figures = {}
    for g in gain_sets:
        for scen in SCENARIOS:
            runs = [loaded[(scen, g, c)] for c in CONTROLLERS if (scen, g, c) in loaded]
            if runs:
                files = plot_runs(runs, out / 'figures', prefix=f'{scen}-{g}-')
                if scen in OVERVIEW_SCENARIOS:   # one page per controller: path, errors, inputs vs bounds
                    files += plot_overviews(runs, out / 'figures', prefix=f'{scen}-{g}-',
                                            names=[controller_of(r.metrics) for r in runs])
                figures[(scen, g)] = [f.relative_to(out).as_posix() for f in files]
                log(f'figures: {scen} ({g}): {len(files)} files')
    claims = {g: evaluate_claims(metrics, g) for g in gain_sets}
    doc = strict_row({'runs': metrics, 'claims': claims})   # strict JSON: NaN/inf -> null (listed)
    (out / 'metrics.json').write_text(json.dumps(doc, indent=1, default=str, allow_nan=False) + '\n')
    notes = (runs_dir / 'notes.txt').read_text().strip().splitlines() if (runs_dir / 'notes.txt').is_file() else []
    text = report_markdown(metrics, claims, figures, index, notes, quick=quick, root=Path(__file__).resolve())
    report = out / 'REPORT.md'
    report.write_text(text)
    return report


def _verdict_counts(cl):
    n = {v: sum(1 for c in cl if c['verdict'] == v) for v in ('holds', 'does not hold', 'not tested')}
    return f"{n['holds']} hold, {n['does not hold']} do not hold, {n['not tested']} not tested"


def report_markdown(metrics, claims, figures, index, notes, quick=False, root: Path | None = None) -> str:
    now = _dt.datetime.now().strftime('%Y-%m-%d %H:%M')
    rev = _git_rev(root.parent if root else Path.cwd())
    L = ['# Reproducing Meradi et al. (2022) from bags', '',
         f'Generated {now} by `scripts/reproduce_paper.sh`{" --quick" if quick else ""} (commit {rev}). '
         'Every number below is computed from the runs\' bags by `quad_psmc.analysis.analyze`; every verdict by '
         '`quad_psmc.analysis.claims` (one check per claim) from those numbers.', '']
    if quick:
        L += [f'> **Quick smoke run**: durations and disturbance windows scaled by {QUICK_FACTOR:g} (trajectories '
              'unchanged). The numbers are not comparable with the paper\'s; this run only shows the pipeline works.',
              '']
    L += ['## Contents', '- [Runs](#runs)', '- [Where this implementation disagrees with the paper]'
          '(#where-this-implementation-disagrees-with-the-paper)', '- [Claims](#claims)',
          '- [Table 3](#table-3)', '- [All scenarios](#all-scenarios)', '- [Figures](#figures)', '']
    # runs
    L += ['## Runs', '', '| run | scenario | controller | gains | status | simulated s | wall s |',
          '|---|---|---|---|---|---|---|']
    by_run = {m.get('run'): m for m in metrics}
    for r in index:
        m = by_run.get(Path(r['run_dir']).name, {})
        sim = m.get('t1_s')
        status = r['status'] if r['status'] != 'ok' else (m.get('run_status') or 'ok')
        if r.get('message') and r['status'] != 'ok':
            status += f": {r['message']}"
        L.append(f"| {Path(r['run_dir']).name} | {r['scenario']} | {r['controller']} | {r['gain_set']} | {status} | "
                 f"{_f(sim)} | {r.get('wall_s') or '—'} |")
    if notes:
        L += [''] + [f'- {n}' for n in notes]
    L.append('')
    # disagreements
    L += ['## Where this implementation disagrees with the paper', '']
    for g, cl in claims.items():
        bad = [c for c in cl if c['verdict'] == 'does not hold']
        untested = [c for c in cl if c['verdict'] == 'not tested']
        L.append(f'**Gain set `{g}`** ({_verdict_counts(cl)}):')
        L.append('')
        if bad:
            L += [f"- *{c['claim']}* ({c['paper']}) **does not hold** here: {c['evidence']}" for c in bad]
        else:
            L.append('- every claim tested holds.')
        if untested:
            L.append(f"- not tested: {', '.join(c['claim'] for c in untested)} (see the claims table).")
        diverged = [m for m in metrics if m.get('gain_set') == g and _usable(m) and _diverged(m)]
        if diverged:
            L.append('- diverged or faulted runs: '
                     + ', '.join(f"{m.get('scenario')}/{controller_of(m)}" for m in diverged)
                     + f' (max position error above {DIVERGED_M:g} m, or the run ended with a fault).')
        t3 = table3_disagreements(metrics, g)
        if t3:
            L.append('- Table 3 cells off by more than 3x: ' + '; '.join(t3) + '.')
        L.append('')
    L += ['Beyond the claims, by construction: the paper gives no trajectory sizes, speeds, durations or wind '
          'coupling; ours are documented in README.md (Scenarios, Wind and uncertainty). The paper\'s Table 3 '
          'compares SMC and IBC of its ref. [28], which are not implemented here; our DSMC stands beside its SMC '
          'only as the closest counterpart, and its IBC rows are listed for reference.', '']
    # claims
    L += ['## Claims', '', 'Each claim of the paper\'s Section 3, the criterion that decides it, and this run\'s '
          'numbers. *not tested*: a run it needs is missing (controller not available in this build) or failed.', '']
    for g, cl in claims.items():
        L += [f'### Gain set `{g}`', '', claims_markdown(cl), '']
    # table 3
    L += ['## Table 3', '', 'Straight line (`table3_line`, `table3_line_wind`): CSE and CEE per input (eq. 29), mean '
          'compute time per step, PRMSE (eq. 30) and ARMSE (eq. 31); the paper\'s values beside ours where a '
          'counterpart exists (our DSMC beside its SMC, our NMPC beside its NMPC; PSMC is not in Table 3).', '']
    for g in claims:
        L += [table3_markdown(metrics, g), '']
    # summary
    L += ['## All scenarios', '', '"max err in window": the largest position error inside each disturbance window '
          '(wind gusts; mass/inertia variation; input disturbance du). "settle s": the time from which the position '
          'error stays below 0.1 m.', '']
    for g in claims:
        L += [f'### Gain set `{g}`', '', summary_markdown(metrics, g), '']
    # figures
    L += ['## Figures', '', 'Per scenario and gain set, all controllers overlaid (DSMC with saturation dash-dotted as '
          "in the paper's Fig. 5), disturbance windows shaded, eq. 28 bounds dashed on the inputs.", '']
    for (scen, g), files in figures.items():
        L += [f'### {scen} — gains `{g}`', '']
        L += [f'![{Path(f).stem}]({f})' for f in files]
        L.append('')
    return '\n'.join(L) + '\n'


# --- progress of a running scenario ---------------------------------------------------------------------
def _alive(pid: int) -> bool:
    """Is process ``pid`` running (a zombie waiting to be reaped is not)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
        return stat[stat.rindex(')') + 2] != 'Z'
    except (OSError, ValueError, IndexError):
        return True


def watch(bag_dir: Path, total_s: float, pid: int, label: str = '', interval: float = 1.0, stream=None) -> int:
    """Print the simulated time a run has recorded (from its growing MCAP) until process ``pid``
    exits. On a terminal one updating line; otherwise a line every 15 s."""
    stream = stream or sys.stdout
    tty = stream.isatty()
    prog = None
    t_start = time.monotonic()
    last_print = 0.0
    shown = False
    while _alive(pid):
        files = storage_files(Path(bag_dir)) if Path(bag_dir).is_dir() else []
        if files and (prog is None or prog.path != files[-1]):
            prog = McapProgress(files[-1])    # the file being written (split by size: the newest)
        ns = prog.poll() if prog else None
        now = time.monotonic()
        sim = (ns or 0) / 1e9
        text = f'  {label}: {sim:5.1f} / {total_s:g} s simulated, {now - t_start:4.0f} s wall'
        if tty:
            stream.write('\r' + text + '   ')
            stream.flush()
            shown = True
        elif now - last_print >= 15:
            if ns is not None:
                stream.write(text + '\n')
                stream.flush()
            last_print = now
        time.sleep(interval)
    if tty and shown:
        stream.write('\r' + ' ' * 100 + '\r')
        stream.flush()
    return 0

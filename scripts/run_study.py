#!/usr/bin/env python3
"""The evaluation campaigns of the study over seeds (issue 13), then the report.

    scripts/run_study.py --out campaigns/study --seeds 0-19 [--mpc-seeds 0-4] [--short] [--workers N]
                         [--gain-sets tuned,hand,paper] [--wind-gains 0.05,0.1,0.4] [--report docs/report/REPORT.md]

Campaign folders under OUT (each one grid of the campaign engine, resumable with the same command):
  main/          every scenario x mode x gain set x seed (seed-independent scenarios: the first seed only)
  sat/           DSMC with saturation (controller.dsmc.saturate=true) in case 2
  wind-G/        the wind scenarios at force gain G (wind claims' sensitivity), DSMC, saturated DSMC, SMC,
                 NMPC, PSMC
--short flies the training set's compressed windows (tuning/training.py) with the evaluation seeds.
--mpc-seeds: fewer seeds for NMPC and PSMC when the machine cannot afford every seed (said in the report).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from quad_psmc.analysis.claims import SEED_INDEPENDENT
from quad_psmc.campaign.engine import Campaign, Options, connect, _close
from quad_psmc.campaign.spec import build_plan, merge_plans, parse_seeds
from quad_psmc.io.config import gain_set
from quad_psmc.tuning.training import TRAINING

SCENARIOS = [t.name for t in TRAINING]
WIND = ('case2_square_wind', 'table3_line_wind')
CHEAP, MPC = ('dsmc', 'smc', 'ibc'), ('nmpc', 'psmc')


def plan(scenarios, modes, gain_sets, seeds, short: bool, extra: dict):
    plans = []
    for t in TRAINING:
        if t.name not in scenarios:
            continue
        ov = dict(extra)
        if short:
            ov.update({'duration': t.duration_s, **dict(t.overrides)})
        s = seeds[:1] if t.name in SEED_INDEPENDENT else seeds
        plans.append(build_plan([t.name], modes, gain_sets, s, ov))
    return merge_plans(plans)


def unique_sets(mode: str, gsets) -> tuple[list, dict]:
    """(the gain sets to run, {alias: the set it equals}): identical gains fly identical runs (the
    in-process loop is deterministic), so a set equal to an earlier one is copied, not run again."""
    run_sets, alias, seen = [], {}, {}
    for g in gsets:
        key = json.dumps(gain_set(g, mode), sort_keys=True)
        if key in seen:
            alias[g] = seen[key]
        else:
            seen[key] = g
            run_sets.append(g)
    return run_sets, alias


def write_aliases(src: Path, dst: Path, mode: str, alias: dict) -> int:
    n = 0
    for a, s in alias.items():
        for f in sorted(src.glob(f'runs/*-{mode}-{s}-*/metrics.json')):
            m = json.loads(f.read_text())
            if m.get('mode') != mode or m.get('gain_set') != s:
                continue
            m['gain_set'], m['aliased_from'] = a, s
            d = dst / 'runs' / f.parent.name.replace(f'-{mode}-{s}-', f'-{mode}-{a}-')
            d.mkdir(parents=True, exist_ok=True)
            (d / 'metrics.json').write_text(json.dumps(m) + '\n')
            n += 1
    return n


def run(out: Path, plans, client, workers) -> None:
    specs = [s for p in plans for s in p.specs]
    base = plans[0]
    for p in plans[1:]:
        base.scenarios.update(p.scenarios)
        base.gain_sets.update(p.gain_sets)
    base.specs = specs
    c = Campaign(base, out, Options(workers=workers, resume=True))
    n = c.run(client=client)
    print(f'run_study: {out}: {n.before + n.done}/{n.total} runs ({n.diverged} diverged, {n.faults} faults) '
          f'in {n.elapsed:.0f} s', file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='run_study')
    ap.add_argument('--out', default='campaigns/study')
    ap.add_argument('--seeds', default='0-19')
    ap.add_argument('--mpc-seeds')
    ap.add_argument('--wind-mpc-seeds', help='NMPC and PSMC seeds at the other force gains (default: --mpc-seeds)')
    ap.add_argument('--gain-sets', default='tuned,hand,paper')
    ap.add_argument('--wind-gains', default='0.05,0.1,0.4')
    ap.add_argument('--short', action='store_true')
    ap.add_argument('--workers', type=int)
    ap.add_argument('--only', default='main,sat,wind', help='which folders to run')
    ap.add_argument('--modes', default='dsmc,smc,ibc,nmpc,psmc', help='tests: fewer modes')
    ap.add_argument('--report', default='docs/report/REPORT.md')
    ap.add_argument('--old', default='docs/report/REPORT-one-seed.md')
    ap.add_argument('--note', action='append', default=[], help="another line for the report's header (repeatable)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    seeds = parse_seeds(a.seeds)
    mseeds = parse_seeds(a.mpc_seeds) if a.mpc_seeds else seeds
    wseeds = parse_seeds(a.wind_mpc_seeds) if a.wind_mpc_seeds else mseeds
    gsets = a.gain_sets.split(',')
    client, cluster = connect(Options(workers=a.workers))
    folders = []
    try:
        only = a.only.split(',')
        modes = a.modes.split(',')
        cheap, mpc = [m for m in CHEAP if m in modes], [m for m in MPC if m in modes]
        sets = {m: unique_sets(m, gsets) for m in cheap + mpc}
        if 'main' in only:
            run(out / 'main', [plan(SCENARIOS, [m], sets[m][0], mseeds if m in MPC else seeds, a.short, {})
                               for m in mpc + cheap], client, a.workers)
            for m, (_, alias) in sets.items():
                write_aliases(out / 'main', out / 'aliases', m, alias)
        if 'sat' in only and 'dsmc' in cheap:
            run(out / 'sat', [plan(['case2_square_wind'], ['dsmc'], sets['dsmc'][0], seeds, a.short,
                                   {'controller.dsmc.saturate': True})], client, a.workers)
            write_aliases(out / 'sat', out / 'aliases-sat', 'dsmc', sets['dsmc'][1])
        for g in (a.wind_gains.split(',') if 'wind' in only and a.wind_gains else []):
            fg = {'wind.force_gain': float(g)}
            run(out / f'wind-{g}', [plan(list(WIND), [m], gsets[:1], wseeds if m in MPC else seeds, a.short, fg)
                                    for m in mpc + [c for c in ('dsmc', 'smc') if c in cheap]], client, a.workers)
            if 'dsmc' in cheap:
                run(out / f'wind-{g}-sat', [plan(['case2_square_wind'], ['dsmc'], gsets[:1], seeds, a.short,
                                               {**fg, 'controller.dsmc.saturate': True})], client, a.workers)
    finally:
        _close(client, cluster)
    folders = sorted(str(p) for p in out.iterdir() if (p / 'runs').is_dir())
    same = '; '.join(f"{m}: {', '.join(f'{k} = {v}' for k, v in al.items())}" for m, (_, al) in sets.items() if al)
    solvers = '; '.join(f"{g}: " + ', '.join(f"{m} {gain_set(g, m).get('solver')}" for m in mpc) for g in gsets)
    args = list(argv if argv is not None else sys.argv[1:])
    shown = [x for i, x in enumerate(args) if x != '--note' and (i == 0 or args[i - 1] != '--note')]
    facts = [f"run on {time.strftime('%Y-%m-%d')} on a {os.cpu_count()}-core machine by scripts/run_study.py "
             f"{' '.join(shown)}", f'MPC solvers per gain set: {solvers}']
    note = ((f'identical gain sets fly identical runs, copied not re-run ({same}); ' if same else '')
            + f'evaluation seeds {a.seeds} ({a.mpc_seeds or a.seeds} for NMPC and PSMC; '
            + f'{a.wind_mpc_seeds or a.mpc_seeds or a.seeds} for them at the other wind force gains)'
            + ('; compressed windows (the training set\'s, docs/tuning.md), not the full scenarios' if a.short else ''))
    cmd = [sys.executable, '-m', 'quad_psmc.cli.study_report', '--campaign', *folders, '--out', a.report,
           '--note', note] + [x for f in facts + a.note for x in ('--note', f)]
    if Path('docs/report/tuning').is_dir():
        cmd += ['--trials', 'docs/report/tuning']
    if Path(a.old).is_file():
        cmd += ['--old', a.old]
    return subprocess.call(cmd)


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""Wall time of the full study as one campaign, what each part costs, and the 1 -> 2 worker speed-up.

    python tools/benchmark_campaign.py                       # the full study: 20 seeds (long)
    python tools/benchmark_campaign.py --seeds 0 --param duration=2   # a quick check of the same grid
    python tools/benchmark_campaign.py --speedup-only --speedup-seeds 0-15
    python tools/benchmark_campaign.py --study-grid             # the study's whole grid (1654 runs), end to end
    python tools/benchmark_campaign.py --study-grid --study-args "--seeds 0 --gain-sets tuned --wind-gains 0.1"

The study: cases 1-3, table3_line, table3_line_wind x dsmc, smc, ibc, nmpc, psmc x tuned, paper
x seeds (default 0-19), in-process engine, default LocalCluster (one worker per core); case 1 and
the calm line do not use their seed, so they fly once per controller and gain set and the other
seeds are recorded as copies (the campaign's seed twins; the printed costs say how many). The MPC
solvers are compiled (or loaded from the cache) before the clock starts. Then a DSMC-only
campaign over the same scenarios (tuned set, every seed flown) runs with --workers 1 and
--workers 2 and the ratio is printed.
Every campaign goes through the real command (python -m quad_psmc.cli.campaign) into a fresh
folder. The load average is printed: numbers measured on a busy machine are not final.

``--study-grid`` times the study instead of the single campaign: ``python -m quad_psmc.cli.study``
(every campaign folder of its plan, then the verdicts and the report, no figures) into a fresh
folder, with ``--study-args`` passed on (the default is the whole grid: seeds 0-19, the tuned, hand
and paper sets, wind gains 0.05, 0.1, 0.4: 1654 runs); target <= 12 min on 2 cores. Then the 1 -> 2
worker speed-up as above (target >= 1.8x).
"""
from __future__ import annotations

import argparse
import csv
import os
import shlex
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = 'case1_figure8,case2_square_wind,case3_helix_mismatch,table3_line,table3_line_wind'
MODES = 'dsmc,smc,ibc,nmpc,psmc'
GAIN_SETS = 'tuned,paper'


def timed(cmd: list, what: str) -> float:
    """Wall time (s) of ``cmd`` run from the repository; exit codes 0 and 1 (runs that faulted) pass."""
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=ROOT)
    wall = time.monotonic() - t0
    if r.returncode not in (0, 1):
        raise SystemExit(f'benchmark_campaign: {what} exited {r.returncode}')
    return wall


def campaign(out: Path, scenarios: str, modes: str, gain_sets: str, seeds: str, params, workers=None,
             every_seed: bool = False) -> float:
    cmd = [sys.executable, '-m', 'quad_psmc.cli.campaign', '--scenarios', scenarios, '--modes', modes,
           '--gain-sets', gain_sets, '--seeds', seeds, '--out', str(out), '--progress-interval', '30']
    if every_seed:
        cmd.append('--every-seed')
    cmd += [a for p in params for a in ('--param', p)]
    if workers:
        cmd += ['--workers', str(workers)]
    return timed(cmd, 'campaign')


def warm_solvers(modes: str, gain_sets: str) -> float:
    """Build every MPC once here, so compiling is not part of the campaign's time."""
    from quad_psmc.io.config import gain_set, quad_params
    from quad_psmc.controllers import make_controller
    t0 = time.monotonic()
    p = quad_params()
    for m in modes.split(','):
        if m in ('nmpc', 'psmc'):
            for g in gain_sets.split(','):
                make_controller(m, p, 0.01, gain_set(g, m))
    return time.monotonic() - t0


def costs(out: Path) -> None:
    with open(out / 'runs.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    by = {'mode': defaultdict(float), 'scenario': defaultdict(float), 'mode/gain_set': defaultdict(float)}
    status = defaultdict(int)
    copies = sum(1 for r in rows if r.get('same_as_seed') not in (None, ''))
    for r in rows:
        w = float(r['wall_s'] or 0)
        by['mode'][r['mode']] += w
        by['scenario'][r['scenario']] += w
        by['mode/gain_set'][f"{r['mode']}/{r['gain_set']}"] += w
        status[r['status']] += 1
    total = sum(by['mode'].values())
    counts = ", ".join(f"{v} {k}" for k, v in sorted(status.items()))
    print(f'  runs: {len(rows)} ({counts}); flown {len(rows) - copies}, '
          f'recorded as seed twins {copies} (scenarios that do not use their seed); summed run time {total:.0f} s')
    for what, d in by.items():
        ranked = sorted(d.items(), key=lambda kv: -kv[1])
        parts = ', '.join(f'{k} {v:.0f} s ({100 * v / max(total, 1e-9):.0f} %)' for k, v in ranked)
        print(f'  by {what}: {parts}')


def study(out: Path, extra: str, workers=None) -> float:
    """Wall time of the study command into ``out`` (runs under out/runs, the report under out/report)."""
    cmd = [sys.executable, '-m', 'quad_psmc.cli.study', '--out', str(out / 'report'), '--runs', str(out / 'runs'),
           '--no-figures', '--progress-interval', '60', *shlex.split(extra)]
    if workers:
        cmd += ['--workers', str(workers)]
    print('  ' + ' '.join(cmd[1:]))
    return timed(cmd, 'the study')


def study_costs(runs: Path) -> None:
    """Each campaign folder's costs, then the runs flown in all of them."""
    folders = sorted(d for d in runs.iterdir() if (d / 'runs.csv').is_file())
    total = 0
    for d in folders:
        with open(d / 'runs.csv', newline='') as f:
            total += sum(1 for _ in csv.DictReader(f))
        print(f'  {d.name}:')
        costs(d)
    print(f'  {total} rows in {len(folders)} campaign folders')


def load() -> str:
    return '/'.join(f'{x:.1f}' for x in os.getloadavg())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', default='0-19', help='seeds of the full study (default 0-19)')
    ap.add_argument('--param', action='append', default=[], help='scenario override passed to every campaign')
    ap.add_argument('--workers', type=int, help='workers of the full study (default: one per core)')
    ap.add_argument('--speedup-seeds', default='0-15',
                    help='seeds of the DSMC-only speed-up campaign (default 0-15: 80 runs, so that the '
                         "cluster's start-up does not dominate)")
    ap.add_argument('--speedup-only', action='store_true', help='skip the full study')
    ap.add_argument('--no-speedup', action='store_true', help='skip the 1 vs 2 worker measurement')
    ap.add_argument('--out', help='keep the campaign folders here (default: a temporary folder)')
    ap.add_argument('--study-grid', action='store_true',
                    help="time the study's whole grid (python -m quad_psmc.cli.study) instead of the single campaign")
    ap.add_argument('--study-args', default='', help="arguments for the study command with --study-grid, e.g. "
                    "'--seeds 0 --gain-sets tuned --wind-gains 0.1' for a quick check")
    args = ap.parse_args(argv)
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix='quad_psmc-bench-'))
    base.mkdir(parents=True, exist_ok=True)
    print(f'benchmark_campaign: {os.cpu_count()} cores, load average {load()} -> {base}')
    if args.study_grid and not args.speedup_only:
        w = warm_solvers(MODES, 'tuned,hand,paper')
        print(f'MPC solvers ready in {w:.1f} s (compiled or loaded from the cache; not counted)')
        wall = study(base / 'study', args.study_args, args.workers)
        print(f"study grid ({args.study_args or 'the default: 1654 runs'}): {wall:.1f} s wall ({wall / 60:.1f} min; "
              f'target <= 12 min for the whole grid on 2 cores), load average now {load()}')
        study_costs(base / 'study' / 'runs')
    elif not args.speedup_only:
        w = warm_solvers(MODES, GAIN_SETS)
        print(f'MPC solvers ready in {w:.1f} s (compiled or loaded from the cache; not counted)')
        out = base / 'study'
        wall = campaign(out, SCENARIOS, MODES, GAIN_SETS, args.seeds, args.param, args.workers)
        print(f'full study ({SCENARIOS}; {MODES}; {GAIN_SETS}; seeds {args.seeds}'
              f'{"; " + " ".join(args.param) if args.param else ""}): {wall:.1f} s wall '
              f'({wall / 60:.1f} min; target <= 25 min for 20 seeds), load average now {load()}')
        costs(out)
    if not args.no_speedup:
        walls = {}
        for n in (1, 2):
            # every seed flies: the ratio is taken on the same, full set of tasks
            # the tuned set: the paper's DSMC diverges within its first steps, so its runs would
            # measure the cluster's start-up rather than the workers' throughput
            walls[n] = campaign(base / f'dsmc-{n}w', SCENARIOS, 'dsmc', 'tuned', args.speedup_seeds, args.param, n,
                                every_seed=True)
        print(f'DSMC-only campaign (tuned set, every seed flown, seeds {args.speedup_seeds}): '
              f'1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s, '
              f'speed-up {walls[1] / walls[2]:.2f}x (target >= 1.8x), '
              f'load average now {load()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

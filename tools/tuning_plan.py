#!/usr/bin/env python3
"""The tuning plan: every step of the tuning study as one resumable command, its estimated cost,
and whether the stored studies already hold it (docs/tuning.md, "The plan").

    python tools/tuning_plan.py                 # the estimate and the step list with their state
    python tools/tuning_plan.py --next 3        # the next three steps still to do, as commands
    python tools/tuning_plan.py --run 2         # run the next two steps (each resumes after a stop)
    python tools/tuning_plan.py --coverage      # which phases of each scenario the training covers

Each step is one command of at most about an hour on 2 cores at the estimated trial cost; a stopped
step is resumed by running it again. Trial costs come from the stored records (wall time of their
trials over their number), else from the older single-study records scaled to the training set's
simulated seconds, else from the stated guess; the machine's load at the time is beside them.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'src' / 'quad_psmc'))

from quad_psmc.io.config import EFFORT_WEIGHT_SETS, TUNING_SEEDS  # noqa: E402
from quad_psmc.tuning.objective import EFFORT_WEIGHTS, W_EFFORT  # noqa: E402
from quad_psmc.tuning.training import (HAND_EVALUATION_SEEDS, SCENARIOS, TRAINING, coverage_markdown,  # noqa: E402
                                       simulated_s)

TUNING = ROOT / 'config' / 'controllers' / 'tuning'
CHEAP, MPC = ('dsmc', 'smc', 'ibc'), ('nmpc', 'psmc')
#: budget levels every (mode, seed) is brought to in turn, so that a stop leaves equal budgets;
#: the last is the budget the convergence rule is checked at (raised where it fails)
LEVELS = (32, 60, 100, 150, 200)
BUDGET = LEVELS[-1]
#: s per trial on 2 cores when nothing is stored: the MPCs at the compute cap (p99 <= 5 ms of each
#: 10 ms step) spend at most half the simulated time computing, flown on two workers
GUESS_S = {'dsmc': 3.0, 'smc': 3.0, 'ibc': 3.0, 'nmpc': 15.0, 'psmc': 15.0}
COMPILE_S = 10.0              # one MPC structure at -O1 (controllers/ocp/cache.py)
STRUCTURES = 36               # controllers.search.MPC_STRUCTURE: 2 x 3 x 3 x 2
STEP_S = 3600.0
#: a study whose every session started at a load average at most this (2 cores) counts as flown alone
QUIET_LOAD = 3.0
WORKERS = 2


def _records() -> dict:
    out = {}
    for f in sorted(TUNING.glob('*.json')):
        r = json.loads(f.read_text())
        if r.get('name'):
            out[r['name']] = r
    return out


def trial_cost(mode: str, records: dict) -> tuple[float, str]:
    """(s per trial, where the number comes from)."""
    mine = [r for r in records.values() if r['mode'] == mode and r.get('trials') and r.get('trials_wall_s')]
    # studies flown beside other work cost more per trial than the plan's steps will (run one at a time)
    quiet = [r for r in mine if r.get('sessions') and all(
        s.get('load_avg_at_start', [QUIET_LOAD + 1])[0] <= QUIET_LOAD for s in r['sessions'])]
    mine = quiet or mine
    if mine:
        n = sum(r['trials'] for r in mine)
        loads = [s.get('load_avg_at_start', [None])[0] for r in mine for s in r.get('sessions', [])]
        loads = [x for x in loads if x is not None]
        load = f', load {min(loads):.1f}-{max(loads):.1f} at start' if loads else ''
        # the batches' wall time, or the runs' own (one worker each, two workers) where a batch was
        # resumed from runs flown in an earlier session
        wall = max(sum(r['trials_wall_s'] for r in mine), sum(r.get('runs_wall_s', 0.0) for r in mine) / WORKERS)
        alone = ' (the studies flown alone)' if quiet else ''
        return wall / n, f'measured over {n} stored trials{alone}{load}'
    return quiet_cost(mode)


def quiet_cost(mode: str) -> tuple[float, str]:
    """(s per trial, source) on a quiet machine: the older single-study records (flown on 2 cores
    with nothing else running) scaled to this training set's simulated seconds, else the guess."""
    legacy = TUNING / 'legacy' / f'{mode}.json'
    if legacy.is_file():
        r = json.loads(legacy.read_text())
        sim = sum(t['duration_s'] * len(t['seeds']) for t in r['training'])
        per = r['wall_s'] / r['trials'] * simulated_s(TRAINING) / sim
        if mode in MPC:
            per = max(per, GUESS_S[mode])
        return per, f'older record ({r["trials"]} trials, {sim:g} s simulated per trial) scaled'
    return GUESS_S[mode], 'guess'


def _done(name: str, level: int, records: dict) -> bool:
    return records.get(name, {}).get('trials', 0) >= level


def steps(records: dict) -> list[dict]:
    """Every step: {'cmd', 'est_s', 'done', 'what'}."""
    cost = {m: trial_cost(m, records)[0] for m in CHEAP + MPC}
    out = []

    def study(mode, seed, extra='', name=None):
        name = name or f'{mode}-s{seed}'
        prev = 0
        for lv in LEVELS:
            n = lv - prev
            out.append({'cmd': f'ros2 run quad_psmc tune {mode} --seed {seed} --trials {lv}{extra}',
                        'est_s': n * cost[mode], 'done': _done(name, lv, records), 'what': f'{name} to {lv}'})
            prev = lv

    for group in (CHEAP, MPC):
        if group == MPC:
            for m in MPC:
                out.append({'cmd': f'python tools/tuning_plan.py --compile {m}', 'est_s': STRUCTURES * COMPILE_S,
                            'done': False, 'what': f'compile the {STRUCTURES} {m} structures (cached)'})
        for lv_i, lv in enumerate(LEVELS):
            for m in group:
                for s in TUNING_SEEDS:
                    prev = LEVELS[lv_i - 1] if lv_i else 0
                    out.append({'cmd': f'ros2 run quad_psmc tune {m} --seed {s} --trials {lv}',
                                'est_s': (lv - prev) * cost[m], 'done': _done(f'{m}-s{s}', lv, records),
                                'what': f'{m}-s{s} to {lv}'})
        for m in group:
            val = TUNING / 'validation' / f'{m}.json'
            ok = val.is_file() and len(json.loads(val.read_text())['by_seed']) == len(TUNING_SEEDS)
            out.append({'cmd': f'ros2 run quad_psmc tune {m} --validate', 'est_s': 20 * cost[m], 'done': ok,
                        'what': f'{m}: every seed on the validation set, chooses tuned'})
    for m in CHEAP + MPC:
        for scen in SCENARIOS:
            study(m, 0, f' --leave-out {scen}', f'{m}-loo-{scen}-s0')
        out.append({'cmd': f'ros2 run quad_psmc tune {m} --validate-loo', 'est_s': 10 * cost[m],
                    'done': (TUNING / 'validation' / f'{m}-loo.json').is_file(), 'what': f'{m}: leave-one-out table'})
        for w in EFFORT_WEIGHTS:
            if w != W_EFFORT:
                study(m, 0, f' --effort-weight {w:g}', f'{m}-w{w:g}-s0')
    effort = ','.join(['tuned-s0'] + list(EFFORT_WEIGHT_SETS.values()))
    out.append({'cmd': 'ros2 run quad_psmc study --out docs/report/effort --runs campaigns/effort '
                       f"--gain-sets {effort} --wind-gains '' --no-figures",
                'est_s': 1800.0, 'done': (ROOT / 'docs' / 'report' / 'effort' / 'REPORT.md').is_file(),
                'what': 'the effort-weight sensitivity of every verdict (after the effort-weight studies)'})
    seeds = f'{HAND_EVALUATION_SEEDS[0]}-{HAND_EVALUATION_SEEDS[-1]}'
    out.append({'cmd': f'ros2 run quad_psmc study --out docs/report/hand-{seeds} --runs campaigns/hand-{seeds} '
                       f'--gain-sets hand --seeds {seeds} --no-figures',
                'est_s': 1800.0, 'done': (ROOT / 'docs' / 'report' / f'hand-{seeds}' / 'REPORT.md').is_file(),
                'what': f'the hand set on seeds it never saw ({seeds}): its verdicts'})
    inst = ','.join(f'tuned-s{s}' for s in TUNING_SEEDS)
    out.append({'cmd': f'ros2 run quad_psmc study --out docs/report --gain-sets tuned,hand,paper,{inst}',
                'est_s': 5 * 1800.0, 'done': False,
                'what': 'the report with every claim over the tuned instances (the lead regenerates it; resumable: '
                        'stop it after an hour, the same command goes on)'})
    return out


def compile_structures(mode: str) -> int:
    """Build (and cache) every structure of ``mode``'s search space once, flying 1 s of it: the
    solvers compile on their first step. Prints each structure's CPU time per step against the cap."""
    import itertools
    import time

    from quad_psmc.controllers.search import Choice
    from quad_psmc.io.config import gain_set
    from quad_psmc.tuning.compute import step_cpu_ms
    from quad_psmc.tuning.study import COMPUTE_CAP_MS, search_space, structure_key
    choices = {k: r for k, r in search_space(mode).items() if isinstance(r, Choice)}
    base = {k: v for k, v in gain_set('hand', mode).items() if k != 'fallback_dsmc'}
    for combo in itertools.product(*(r.options for r in choices.values())):
        g = dict(base, **{r.key: v for r, v in zip(choices.values(), combo)})
        t0 = time.monotonic()
        p99 = step_cpu_ms(mode, g, seconds=1.0)
        ok = 'admissible' if p99 <= COMPUTE_CAP_MS else 'over the cap'
        print(f'{mode} {structure_key(g)}: CPU p99 {p99:.2f} ms per step ({ok}); built and flown in '
              f'{time.monotonic() - t0:.1f} s', flush=True)
    return 0


def _fmt_h(s: float) -> str:
    return f'{s / 3600:.1f} h'


def report(records: dict) -> None:
    print(f'Budget: {BUDGET} trials x {len(TUNING_SEEDS)} seeds x 5 modes; one trial flies '
          f'{simulated_s(TRAINING):g} s of training flight; load now {os.getloadavg()[0]:.1f} on '
          f'{os.cpu_count()} cores.')
    print('| mode | s per trial (2 cores) | from | main studies (5 seeds) | quiet machine: s per trial, studies |')
    print('|---|---|---|---|---|')
    total = quiet = 0.0
    for m in CHEAP + MPC:
        c, src = trial_cost(m, records)
        q, _ = quiet_cost(m)
        main = BUDGET * len(TUNING_SEEDS) * c
        total += main
        quiet += BUDGET * len(TUNING_SEEDS) * q
        print(f'| {m} | {c:.1f} | {src} | {_fmt_h(main)} | {q:.1f}, {_fmt_h(BUDGET * len(TUNING_SEEDS) * q)} |')
    print(f'\nMain studies on a quiet machine (the older records, scaled): {_fmt_h(quiet)}.')
    st = steps(records)
    todo = sum(s['est_s'] for s in st if not s['done'])
    print(f'\nMain studies: {_fmt_h(total)}; every step (with leave-one-out, effort weights, validation, MPC '
          f'compiles, the hand set\'s campaign): {_fmt_h(sum(s["est_s"] for s in st))}; still to do: {_fmt_h(todo)}.\n')
    long = [s['what'] for s in st if s['est_s'] > 1.25 * STEP_S]
    if long:
        print(f'Steps over an hour at this cost (each resumes where it stops): {"; ".join(long)}.\n')
    for i, s in enumerate(st, 1):
        flag = 'done' if s['done'] else 'todo'
        print(f'{i:3d} [{flag}] ~{s["est_s"] / 60:5.0f} min  {s["cmd"]}   # {s["what"]}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--next', type=int, metavar='N', help='print the next N steps still to do')
    ap.add_argument('--run', type=int, metavar='N', help='run the next N steps still to do')
    ap.add_argument('--compile', choices=MPC, help='build every structure of an MPC once (a step)')
    ap.add_argument('--coverage', action='store_true', help='print which phases the training windows cover')
    args = ap.parse_args(argv)
    if args.compile:
        return compile_structures(args.compile)
    if args.coverage:
        print(coverage_markdown())
        return 0
    records = _records()
    if args.next is None and args.run is None:
        report(records)
        return 0
    todo = [s for s in steps(records) if not s['done']][:args.next or args.run]
    for s in todo:
        if args.next is not None:
            print(s['cmd'])
            continue
        print(f'== {s["cmd"]}', flush=True)
        cmd = (s['cmd'].replace('ros2 run quad_psmc tune', f'{sys.executable} -m quad_psmc.cli.tune')
               .replace('ros2 run quad_psmc campaign', f'{sys.executable} -m quad_psmc.cli.campaign')
               .replace('ros2 run quad_psmc study', f'{sys.executable} -m quad_psmc.cli.study'))
        rc = subprocess.call(shlex.split(cmd), cwd=ROOT)
        if rc != 0:
            print(f'tuning_plan: step failed with exit {rc}: {s["cmd"]}', file=sys.stderr)
            return rc
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""Benchmark of the SIL: lockstep speed of the ROS graph and start-up time to the first step.

    scripts/benchmark.py [--scenario helix] [--mode dsmc] [--repeat 3]

Prints, for each run: simulated seconds per wall second of the lockstep graph, the time from
launching the node processes to the plant's first step, and the in-process loop's speed for
the same scenario (the ceiling the graph's messaging overhead is measured against).
Run it through scripts/env.sh (or from scripts/benchmark.sh, which sets up first).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def graph_run(scenario, mode, out):
    t0 = time.time()
    r = subprocess.run([str(ROOT / 'scripts' / 'run_scenario.sh'), scenario, mode, '--out', str(out)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'benchmark: run failed: {r.stderr.strip()}')
    m = json.loads((out / 'metrics.json').read_text())
    return {'speed': m['speed_x_realtime'], 'startup': m['first_step_unix_s'] - t0, 'wall': time.time() - t0,
            'prmse_cm': m['prmse_cm'], 'p50_ms': m['compute_time_ms']['p50']}


def in_process(scenario, mode):
    from quad_psmc.io.config import quad_params
    from quad_psmc.controllers import make_controller
    from quad_psmc.io.config import gain_set
    from quad_psmc.io.scenario import load_scenario
    from quad_psmc.core.simulation import run_scenario_in_process
    s = load_scenario(scenario)
    p = quad_params()
    ctrl = make_controller(mode, p, s['dt'], gain_set('tuned', mode))
    if hasattr(ctrl, 'warmup'):
        ctrl.warmup()
    t0 = time.perf_counter()
    r = run_scenario_in_process(s, ctrl, p)
    return {'speed': s['duration'] / (time.perf_counter() - t0), 'prmse_cm': r.prmse_cm()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='helix')
    ap.add_argument('--mode', default='dsmc')
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(f'# quad_psmc benchmark: {args.scenario} / {args.mode}, {os.cpu_count()} cores, '
          f'{time.strftime("%Y-%m-%d %H:%M")}')
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.repeat):
            r = graph_run(args.scenario, args.mode, Path(d) / f'run{i}')
            rows.append(r)
            print(f'graph run {i + 1}: lockstep {r["speed"]:6.1f}x real time, start-up to first step '
                  f'{r["startup"]:5.2f} s, whole script {r["wall"]:5.1f} s, controller p50 {r["p50_ms"]:.3f} ms, '
                  f'PRMSE {r["prmse_cm"]:.3f} cm')
    ip = in_process(args.scenario, args.mode)
    med = statistics.median(r['speed'] for r in rows)
    print(f'in-process loop (no ROS): {ip["speed"]:6.1f}x real time, PRMSE {ip["prmse_cm"]:.3f} cm')
    print(f'median lockstep speed: {med:.1f}x real time; median start-up: '
          f'{statistics.median(r["startup"] for r in rows):.2f} s')


if __name__ == '__main__':
    main()

#!/usr/bin/env python3
"""Per-step solve times of NMPC and PSMC for each solver on one in-process closed-loop run.

    python scripts/benchmark_mpc.py [--gain-set tuned|paper] [--trajectory helix] [--duration 15]
                                    [--modes nmpc,psmc] [--solvers ipopt_paper,ipopt,fatrop]
    python scripts/benchmark_mpc.py --table [--gain-set paper] [--duration 20]

``--table``: PRMSE per trajectory (and from case 1's start, and under a 2 s push) for the gain
set as configured (its own solver), the numbers of docs/mpc.md.

For every (mode, solver): the solver's wall time per step (median, p99, max), the whole
``compute()`` per step, iterations, fallbacks, PRMSE, the largest |u - u_fatrop| along the run and
in-process steps per second (plant + trajectory + controller). All solvers run on compiled code
(cached; the first run of a new problem compiles it, ~10-15 s). The time budget is switched off so
that every solver closes the loop by itself; ``>budget`` counts the steps that would have missed it.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'src' / 'quad_psmc'))

from quad_psmc.io.config import gain_set  # noqa: E402
from quad_psmc.controllers.nmpc import NMPC  # noqa: E402
from quad_psmc.controllers.ocp import SOLVERS  # noqa: E402
from quad_psmc.controllers.psmc import PSMC  # noqa: E402
from quad_psmc.core.model import QuadParams  # noqa: E402
from quad_psmc.core.simulation import run_closed_loop  # noqa: E402
from quad_psmc.core.trajectories import make_trajectory  # noqa: E402

CLASSES = {'nmpc': NMPC, 'psmc': PSMC}


class Recording:
    """Wraps a controller, keeps every step's info dict."""

    def __init__(self, ctrl):
        self.ctrl, self.infos = ctrl, []
        self.horizon, self.preview_step = ctrl.horizon, ctrl.preview_step

    def compute(self, x, ref):
        out = self.ctrl.compute(x, ref)
        self.infos.append(out.info)
        return out



CASE1_X0 = np.zeros(12)
CASE1_X0[[0, 2, 4]] = [1.0, -0.5, 0.5]
CASE1_X0[[6, 8, 10]] = np.radians([-15.0, 35.0, 40.0])


def push(k, t):
    """0.2 N (x), -0.1 N (y) for 2 s."""
    return {'force': (0.2, -0.1, 0.0)} if 1.0 <= t < 3.0 else {}


def table(args, p) -> None:
    cases = [(k, None, None) for k in ('hover', 'line', 'helix', 'figure8', 'square')]
    cases += [('figure8', CASE1_X0, 'case-1 start'), ('hover', None, 'push')]
    print(f'# {args.gain_set} gain set as configured, {args.duration:g} s each, in-process')
    print(f"{'mode':5} {'trajectory':22} {'PRMSE cm':>10} {'max cm':>9} {'xy RMSE cm':>10} {'z RMSE cm':>9} "
          f"{'fallb':>5} {'band':>5} {'step med':>8} {'p99':>6}")
    for mode in args.modes.split(','):
        gains = gain_set(args.gain_set, mode)
        ctrl = CLASSES[mode](p, 0.01, dict(gains, budget_ms=0.0))
        ctrl.warmup()
        for kind, x0, label in cases:
            ctrl.reset()
            name = kind + (f' ({label})' if label else '')
            try:
                r = run_closed_loop(ctrl, make_trajectory(kind), args.duration, p, x0=x0,
                                    disturbance=push if label == 'push' else None)
            except FloatingPointError as exc:
                print(f'{mode:5} {name:22} diverged: {exc}')
                continue
            e = r.ref_pos - r.x[:, [0, 2, 4]]
            xy = 100 * np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))
            z = 100 * np.sqrt(np.mean(e[:, 2] ** 2))
            band = getattr(ctrl, 'band_active_total', 0)
            step = r.compute_s * 1e3
            print(f'{mode:5} {name:22} {r.prmse_cm():10.4f} {100 * r.position_error().max():9.3f} {xy:10.4f} '
                  f'{z:9.4f} {ctrl.fallbacks_total:5d} {band:5d} {np.median(step):8.2f} '
                  f'{np.percentile(step, 99):6.2f}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--gain-set', default='tuned')
    ap.add_argument('--trajectory', default='helix')
    ap.add_argument('--duration', type=float, default=15.0)
    ap.add_argument('--modes', default='nmpc,psmc')
    ap.add_argument('--solvers', default='ipopt_paper,ipopt,fatrop')
    ap.add_argument('--budget-ms', type=float, default=None, help='deadline to count against (default: the set\'s)')
    ap.add_argument('--graph-scenario', default='case2_square_wind',
                    help="also run this scenario in the lockstep graph per mode ('' to skip)")
    ap.add_argument('--table', action='store_true', help='PRMSE table of the gain set instead of the solver timing')
    args = ap.parse_args(argv)
    p = QuadParams()
    if args.table:
        table(args, p)
        return 0
    solvers = [s for s in args.solvers.split(',') if s]
    for s in solvers:
        if s not in SOLVERS:
            ap.error(f"unknown solver '{s}'; valid: {', '.join(SOLVERS)}")
    print(f'# {args.gain_set} gain set, {args.trajectory} {args.duration:g} s from hover, in-process, dt = 10 ms')
    print(f"{'mode':5} {'solver':12} {'solve med':>9} {'p99':>7} {'max':>7} {'step med':>9} {'p99':>7} "
          f"{'iter':>5} {'>budget':>7} {'fallb':>5} {'PRMSE cm':>9} {'|du|max':>9} {'steps/s':>8}")
    for mode in args.modes.split(','):
        gains = gain_set(args.gain_set, mode)
        budget = args.budget_ms if args.budget_ms is not None else float(gains.get('budget_ms', 0.0)) or 10.0
        u_fast = None
        rows = []
        for solver in solvers:
            ctrl = CLASSES[mode](p, 0.01, dict(gains, solver=solver, budget_ms=0.0))
            t0 = time.perf_counter()
            ctrl.warmup()
            t_warm = time.perf_counter() - t0
            rec = Recording(ctrl)
            t0 = time.perf_counter()
            r = run_closed_loop(rec, make_trajectory(args.trajectory), args.duration, p)
            wall = time.perf_counter() - t0
            solve = np.array([i['solve_time_s'] for i in rec.infos]) * 1e3
            step = r.compute_s * 1e3
            iters = np.array([i['iterations'] for i in rec.infos])
            rows.append((solver, solve, step, iters, ctrl.fallbacks_total, r, wall, t_warm, ctrl.ocp.cache_hit))
            if solver == 'fatrop':
                u_fast = r.u_cmd
        for solver, solve, step, iters, fb, r, wall, t_warm, hit in rows:
            du = float(np.abs(r.u_cmd - u_fast).max()) if u_fast is not None else float('nan')
            print(f'{mode:5} {solver:12} {np.median(solve):9.2f} {np.percentile(solve, 99):7.2f} {solve.max():7.2f} '
                  f'{np.median(step):9.2f} {np.percentile(step, 99):7.2f} {np.median(iters):5.0f} '
                  f'{int(np.sum(step > budget)):7d} {fb:5d} {r.prmse_cm():9.4f} {du:9.2e} {len(step) / wall:8.0f}'
                  f'   (warmup {t_warm:.1f} s, {"cached" if hit else "compiled now"})')
    print('# times in ms; "solve" = the NLP solver call, "step" = the whole compute(); '
          f'>budget: steps over {budget:g} ms; |du|max vs the fatrop run')
    if args.graph_scenario:
        # the lockstep speed of a full case in the ROS graph (fast default solver), via run_scenario.sh
        import json
        import subprocess
        import tempfile
        root = Path(__file__).resolve().parents[1]
        print(f'# lockstep ROS graph, {args.graph_scenario}, fast default solver')
        for mode in args.modes.split(','):
            with tempfile.TemporaryDirectory() as d:
                r = subprocess.run([str(root / 'scripts' / 'run_scenario.sh'), args.graph_scenario, mode, '--out', d],
                                   capture_output=True, text=True)
                if r.returncode != 0:
                    print(f'{mode:5} run failed: {r.stderr.strip()}')
                    continue
                m = json.loads((Path(d) / 'metrics.json').read_text())
                t = m['compute_time_ms']
                print(f"{mode:5} {m['speed_x_realtime']:5.1f}x real time ({m['steps']} steps in "
                      f"{m['wall_time_s']:.1f} s), controller p50 {t['p50']:.2f} / p99 {t['p99']:.2f} ms, "
                      f"PRMSE {m['prmse_cm']:.2f} cm")
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""NMPC and PSMC in process: per mode and solver the solve and whole-step times and the in-process
loop's real-time factor; the real-time iteration's accuracy against the converged solver; where a
step's time goes outside the solver; the PRMSE table of docs/mpc.md.

    python tools/benchmark_mpc.py [--modes nmpc,psmc] [--solvers rti,fatrop,ipopt] [--scenario helix]
                                    [--duration 30] [--repeat 3]
    python tools/benchmark_mpc.py --accuracy [--modes nmpc,psmc] [--duration 20]
    python tools/benchmark_mpc.py --profile [--modes nmpc,psmc] [--solvers rti]
    python tools/benchmark_mpc.py --candidates [--modes nmpc,psmc] [--duration 10]
    python tools/benchmark_mpc.py --table [--gain-set paper] [--duration 20]

Timing: each (mode, solver) runs the scenario (default helix, 30 s) in process with
``core.simulation.run_scenario_in_process`` (with the controller node's rescue); the solvers of a
mode take turns within each repeat, so they share the machine's load. "solve" is the solver call
(all RTI iterations), "step" the whole control step (``core.step``: guards and ``compute()``),
"RTx" simulated seconds per wall second of the whole loop (plant, trajectory, controller), "RTx
cpu" per second of this process's CPU time (on a loaded machine the wall clock also counts the
time other processes had the core). No time
budget (every solver closes the loop by itself). All code is compiled (cached; a new problem
compiles once, ~5-15 s).

``--accuracy``: RTI against the converged FATROP solution on the five trajectories (from rest) and
the paper's cases 1-3 (scenario files): PRMSE, and whether RTI is within 5 % (or 0.05 cm, whichever
is larger) of the converged solver. ``--candidates``: the QP solvers HPIPM, OSQP, qrqp and FATROP
stopped after one iteration, on the states of a converged run: solve time and command error.
"""
from __future__ import annotations

import argparse
import builtins
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'src' / 'quad_psmc'))

from quad_psmc.io.config import gain_set  # noqa: E402
from quad_psmc.controllers.dsmc import DSMC  # noqa: E402
from quad_psmc.controllers.nmpc import NMPC  # noqa: E402
from quad_psmc.controllers.ocp import SOLVERS  # noqa: E402
from quad_psmc.controllers.psmc import PSMC  # noqa: E402
from quad_psmc.core.model import QuadParams  # noqa: E402
from quad_psmc.io.scenario import load_scenario  # noqa: E402
from quad_psmc.core.simulation import run_closed_loop, run_scenario_in_process  # noqa: E402
from quad_psmc.core.trajectories import make_trajectory  # noqa: E402

CLASSES = {'nmpc': NMPC, 'psmc': PSMC}
_LINES: list[str] = []


def print(*parts):  # noqa: A001 - progress while long runs go on, and a copy for --out
    line = ' '.join(str(x) for x in parts)
    _LINES.append(line)
    builtins.print(line, flush=True)


def write_out(path: str, argv) -> None:
    """What was printed, as markdown: the command, when, the machine's load, the output."""
    load = ' '.join(f'{v:.1f}' for v in os.getloadavg())
    Path(path).write_text(f"# `{' '.join(['python tools/benchmark_mpc.py', *argv])}`\n\n"
                          f"{time.strftime('%Y-%m-%d %H:%M')}, load average at the end {load} "
                          f"({os.cpu_count()} cores)\n\n```\n" + '\n'.join(_LINES) + '\n```\n')
TRAJECTORIES = ('hover', 'line', 'helix', 'figure8', 'square')
CASES = ('case1_figure8', 'case2_square_wind', 'case3_helix_mismatch')
CASE1_X0 = np.zeros(12)
CASE1_X0[[0, 2, 4]] = [1.0, -0.5, 0.5]
CASE1_X0[[6, 8, 10]] = np.radians([-15.0, 35.0, 40.0])


class Recording:
    """Wraps a controller, keeps every step's info dict."""

    needs_domain = True     # an optimiser: the loop's domain guard hands tumbling states to the rescue

    def __init__(self, ctrl):
        self.ctrl, self.infos, self.cpu = ctrl, [], []
        self.horizon, self.preview_step = ctrl.horizon, ctrl.preview_step

    def compute(self, x, ref):
        c0 = time.thread_time()
        out = self.ctrl.compute(x, ref)
        self.cpu.append(time.thread_time() - c0)
        self.infos.append(out.info)
        return out


def controller(p, gains_name: str, mode: str, **overrides):
    """A warmed-up controller of ``mode`` with the named gain set; the caller supplies the fallback
    DSMC's gains (the tuned DSMC set, saturated), as the controller node does."""
    gains = dict(gain_set(gains_name, mode), budget_ms=0.0, fallback_dsmc=gain_set('tuned', 'dsmc'))
    ctrl = CLASSES[mode](p, 0.01, dict(gains, **overrides))
    t0 = time.perf_counter()
    ctrl.warmup()
    ctrl.warmup_s = time.perf_counter() - t0
    return ctrl


def rescue(p):
    """The controller node's rescue (saturated tuned DSMC) for the loop's domain guard."""
    return DSMC(p, 0.01, dict(gain_set('tuned', 'dsmc'), saturate=True))


def pct(a, q):
    return float(np.percentile(a, q)) if len(a) else float('nan')


# ---------------------------------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------------------------------
def timed_run(ctrl, scenario, p) -> dict:
    ctrl.reset()
    rec = Recording(ctrl)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_scenario_in_process(scenario, rec, p, rescue=rescue(p))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {'solve': np.array([i['solve_time_s'] for i in rec.infos]) * 1e3, 'step': r.compute_s * 1e3,
            'cpu': np.array(rec.cpu) * 1e3,
            'iters': np.array([i['iterations'] for i in rec.infos]), 'fallbacks': ctrl.fallbacks_total,
            'prmse': r.prmse_cm(), 'u': r.u_cmd, 'rtx': scenario['duration'] / wall,
            'rtx_cpu': scenario['duration'] / cpu}


def timing(args, p) -> None:
    scenario = load_scenario(args.scenario)
    if args.duration:
        scenario['duration'] = args.duration
    solvers = [s for s in args.solvers.split(',') if s]
    print(f"# {args.gain_set} gains, scenario {scenario['name']} {scenario['duration']:g} s in process, "
          f"{args.repeat} repeat(s), solvers taking turns; times in ms")
    print(f"{'mode':5} {'solver':11} {'solve med':>9} {'p99':>6} {'step med':>8} {'p99':>6} {'cpu med':>7} {'p99':>6} "
          f"{'iter':>4} "
          f"{'fallb':>5} {'PRMSE cm':>9} {'|du|max':>8} {'RTx':>6} {'RTx cpu':>7}")
    for mode in args.modes.split(','):
        ctrls = {s: controller(p, args.gain_set, mode, solver=s) for s in solvers}
        runs = {s: [] for s in solvers}
        for _ in range(args.repeat):
            for s in solvers:
                runs[s].append(timed_run(ctrls[s], scenario, p))
        ref_u = runs[solvers[-1]][0]['u'] if 'fatrop' not in runs else runs['fatrop'][0]['u']
        for s in solvers:
            rs = runs[s]
            solve, step = np.concatenate([r['solve'] for r in rs]), np.concatenate([r['step'] for r in rs])
            cpu = np.concatenate([r['cpu'] for r in rs])
            du = float(np.abs(rs[0]['u'] - ref_u).max())
            print(f"{mode:5} {s:11} {np.median(solve):9.3f} {pct(solve, 99):6.3f} {np.median(step):8.3f} "
                  f"{pct(step, 99):6.3f} {np.median(cpu):7.3f} {pct(cpu, 99):6.3f} "
                  f"{np.median(np.concatenate([r['iters'] for r in rs])):4.0f} "
                  f"{rs[0]['fallbacks']:5d} {rs[0]['prmse']:9.5f} {du:8.1e} "
                  f"{np.median([r['rtx'] for r in rs]):6.1f} {np.median([r['rtx_cpu'] for r in rs]):7.1f}")
    print('# cpu: the thread CPU time of compute() (what preemption by other processes does not add); '
          '|du|max: largest command difference along the run against fatrop; RTx: simulated / wall seconds, '
          'RTx cpu: simulated / process CPU seconds (what a loaded machine does not take away), medians over '
          'the repeats')


# ---------------------------------------------------------------------------------------------------
# accuracy of the real-time iteration
# ---------------------------------------------------------------------------------------------------
def accuracy_runs(ctrl, p, duration: float, only=None):
    """(label, SimResult) for the five trajectories from rest and the cases 1-3 (or those in ``only``)."""
    for kind in TRAJECTORIES:
        if only and kind not in only:
            continue
        ctrl.reset()
        yield kind, run_closed_loop(ctrl, make_trajectory(kind), duration, p, rescue=rescue(p))
    for name in CASES:
        if only and name not in only:
            continue
        ctrl.reset()
        yield name, run_scenario_in_process(load_scenario(name), ctrl, p, rescue=rescue(p))


def accuracy(args, p) -> int:
    print(f'# RTI against the converged solver (fatrop), {args.gain_set} gains; trajectories {args.duration:g} s '
          'from rest, cases as their scenario files; PRMSE in cm; bound: 5 % or 0.05 cm, whichever is larger')
    print(f"{'mode':5} {'run':22} {'converged':>10} {'rti':>10} {'ratio':>7} {'bound':>7} {'ok':>3} "
          f"{'fallb c/r':>9} {'rescues c/r':>11} {'max err c/r m':>14}")
    failures = 0
    for mode in args.modes.split(','):
        conv = controller(p, args.gain_set, mode, solver='fatrop')
        rti = controller(p, args.gain_set, mode, solver='rti')
        only = args.only.split(',') if args.only else None
        for (label, a), (_, b) in zip(accuracy_runs(conv, p, args.duration, only),
                                      accuracy_runs(rti, p, args.duration, only)):
            ok = compare(mode, label, a, b, conv.fallbacks_total, rti.fallbacks_total)
            if a.rescues or b.rescues:
                # the vehicle tumbled (the rescue flew): the verdict is on the flight before that
                lost = [float(r.t[np.argmax(r.rescued)]) if r.rescues else float('nan') for r in (a, b)]
                n = int(round(np.nanmin(lost) / 0.01))
                print(f'{"":5}   tumbled (rescue flying) from t = {lost[0]:.2f} / {lost[1]:.2f} s; before that:')
                ok = compare(mode, f'  t < {np.nanmin(lost):.2f} s', window(a, n), window(b, n), 0, 0)
            failures += not ok
    return 1 if failures else 0


def window(r, n: int):
    """The first ``n`` steps of a SimResult."""
    return type(r)(**{k: (getattr(r, k)[:n] if isinstance(getattr(r, k), np.ndarray) else getattr(r, k))
                      for k in r.__dataclass_fields__})


def compare(mode: str, label: str, a, b, fb_a: int, fb_b: int) -> bool:
    pa, pb = a.prmse_cm(), b.prmse_cm()
    bound = max(0.05 * pa, 0.05)
    ok = abs(pb - pa) <= bound
    print(f"{mode:5} {label:22} {pa:10.4f} {pb:10.4f} {pb / max(pa, 1e-12):7.4f} {bound:7.3f} "
          f"{'yes' if ok else 'NO':>3} {fb_a:4d}/{fb_b:<4d} {a.rescues:5d}/{b.rescues:<5d} "
          f"{a.position_error().max():6.3f}/{b.position_error().max():<6.3f}")
    return ok


# ---------------------------------------------------------------------------------------------------
# where a step's time goes
# ---------------------------------------------------------------------------------------------------
def _timer(fn, name: str, acc: dict):
    def wrapper(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            acc.setdefault(name, []).append(time.perf_counter() - t0)
    return wrapper


def profile(args, p) -> None:
    scenario = load_scenario(args.scenario)
    scenario['duration'] = args.duration or 10.0
    print(f"# where compute() spends its time, {scenario['name']} {scenario['duration']:g} s, median us per step")
    for mode in args.modes.split(','):
        for s in [s for s in args.solvers.split(',') if s]:
            ctrl = controller(p, args.gain_set, mode, solver=s)
            acc = {}
            for obj, name in ((ctrl, '_inputs'), (ctrl, '_solve'), (ctrl, '_initial_guess'), (ctrl.ocp, 'solve')):
                setattr(obj, name, _timer(getattr(obj, name), name, acc))
            ctrl._ref = _timer(ctrl._ref, 'reference', acc)
            r = run_scenario_in_process(scenario, ctrl, p, rescue=rescue(p))
            step = np.median(r.compute_s) * 1e6
            med = {k: np.median(v) * 1e6 for k, v in acc.items()}
            outside = step - med['_inputs'] - med['reference'] - med['_solve']
            print(f"{mode:5} {s:11} step {step:6.1f} = inputs {med['_inputs']:5.1f} "
                  f"+ reference {med['reference']:5.1f} "
                  f"+ _solve {med['_solve']:6.1f} (guess {med['_initial_guess']:4.1f}, solver {med['solve']:6.1f}) "
                  f"+ rest {outside:5.1f}")


# ---------------------------------------------------------------------------------------------------
# which QP solver (or one-iteration NLP solver) for the real-time iteration
# ---------------------------------------------------------------------------------------------------
CANDIDATES = {'rti/hpipm': {'solver': 'rti', 'rti_qp': 'hpipm'}, 'rti/osqp': {'solver': 'rti', 'rti_qp': 'osqp'},
              'rti/qrqp': {'solver': 'rti', 'rti_qp': 'qrqp'}, 'fatrop/1 iter': {'solver': 'fatrop', 'max_iter': 1}}


def replay(ctrl, states, previews):
    """The controller on a recorded run's states (its own warm start carried along): (u, solve ms)."""
    ctrl.reset()
    us, ts = [], []
    for x, ref in zip(states, previews):
        out = ctrl.compute(x, ref)
        us.append(out.u)
        ts.append(out.info['solve_time_s'] * 1e3)
    return np.array(us), np.array(ts)


def candidates(args, p) -> None:
    """Replays a converged closed-loop run's states through each candidate: solve time and distance
    of its command from the converged one. 'fatrop/1 iter' is FATROP stopped after one iteration
    from the shifted warm start, its iterate taken as if it had succeeded."""
    duration = args.duration or 10.0
    print(f'# RTI candidates on the states of a converged (fatrop) run, {args.gain_set} gains, figure8 '
          f'{duration:g} s; solve ms and |u - u_converged| (N, N m)')
    print(f"{'mode':5} {'candidate':14} {'solve med':>9} {'p99':>7} {'|du| med':>9} {'|du| max':>9}")
    traj = make_trajectory('figure8')
    for mode in args.modes.split(','):
        conv = controller(p, args.gain_set, mode, solver='fatrop')
        states = run_closed_loop(conv, traj, duration, p).x
        previews = [traj.preview(0.01 * k, conv.horizon + 1, conv.preview_step) for k in range(len(states))]
        u_conv, _ = replay(conv, states, previews)
        for name, over in CANDIDATES.items():
            c = controller(p, args.gain_set, mode, **over)
            if over['solver'] == 'fatrop':
                c.ocp.status = lambda stats: (True, 'one_iteration')
            u, t = replay(c, states, previews)
            du = np.abs(u - u_conv).max(axis=1)
            print(f'{mode:5} {name:14} {np.median(t):9.3f} {pct(t, 99):7.3f} {np.median(du):9.1e} {du.max():9.1e}')


# ---------------------------------------------------------------------------------------------------
# the docs table
# ---------------------------------------------------------------------------------------------------
def push(k, t):
    """0.2 N (x), -0.1 N (y) for 2 s."""
    return {'force': (0.2, -0.1, 0.0)} if 1.0 <= t < 3.0 else {}


def table(args, p) -> None:
    cases = [(k, None, None) for k in TRAJECTORIES]
    cases += [('figure8', CASE1_X0, 'case-1 start'), ('hover', None, 'push')]
    print(f'# {args.gain_set} gain set as configured, {args.duration:g} s each, in-process')
    print(f"{'mode':5} {'trajectory':22} {'PRMSE cm':>10} {'max cm':>9} {'xy RMSE cm':>10} {'z RMSE cm':>9} "
          f"{'fallb':>5} {'band':>5} {'step med':>8} {'p99':>6}")
    for mode in args.modes.split(','):
        ctrl = controller(p, args.gain_set, mode)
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
                  f'{z:9.4f} {ctrl.fallbacks_total:5d} {band:5d} {np.median(step):8.2f} {pct(step, 99):6.2f}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--gain-set', default='tuned')
    ap.add_argument('--scenario', default='helix', help='scenario of the timing runs (name or path)')
    ap.add_argument('--duration', type=float, default=None,
                    help='simulated s (timing: the scenario\'s; --accuracy/--table: 20 s per trajectory)')
    ap.add_argument('--modes', default='nmpc,psmc')
    ap.add_argument('--solvers', default='rti,fatrop,ipopt')
    ap.add_argument('--repeat', type=int, default=1, help='timing runs per (mode, solver), taking turns')
    what = ap.add_mutually_exclusive_group()
    what.add_argument('--accuracy', action='store_true', help='RTI against the converged solver (PRMSE)')
    what.add_argument('--profile', action='store_true', help="where compute()'s time goes outside the solver")
    what.add_argument('--table', action='store_true', help='PRMSE table of the gain set (docs/mpc.md)')
    ap.add_argument('--only', help='--accuracy: only these runs (comma-separated trajectory or case names)')
    ap.add_argument('--out', help='also write the output (markdown, with the command and the load) here')
    what.add_argument('--candidates', action='store_true',
                      help='QP solvers (and one-iteration FATROP) for the real-time iteration: time and accuracy')
    args = ap.parse_args(argv)
    for s in args.solvers.split(','):
        if s and s not in SOLVERS:
            ap.error(f"unknown solver '{s}'; valid: {', '.join(SOLVERS)}")
    p = QuadParams()
    rc = 0
    if args.accuracy or args.table:
        args.duration = args.duration or 20.0
        rc = accuracy(args, p) if args.accuracy else table(args, p) or 0
    elif args.profile or args.candidates:
        (profile if args.profile else candidates)(args, p)
    else:
        timing(args, p)
    if args.out:
        write_out(args.out, sys.argv[1:] if argv is None else argv)
    return rc


if __name__ == '__main__':
    sys.exit(main())

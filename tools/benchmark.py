#!/usr/bin/env python3
"""Benchmark of the SIL graph: how close the lockstep graph gets to the DDS round-trip floor.

    python tools/benchmark.py [--modes dsmc,nmpc,psmc] [--repeat 1] [--scenario helix]
                                [--floor-n 2000] [--no-floor] [--no-in-process] [--realtime 60]
                                [--rt-priorities 0,default] [--lockstep-priorities default]
                                [--profile DIR] [--keep DIR]

Prints, in one run:
- the round-trip floor: one PoseStamped -> WrenchStamped round trip between two rclpy processes
  (tools/roundtrip.py), typed (rclpy messages) and raw (bytes, as the nodes send them), and the
  lockstep speed a graph doing nothing else would reach at 100 Hz;
- per mode, repeat and ``--lockstep-priorities`` entry (the SCHED_FIFO priority of plant and
  controller; default: run_scenario.sh's choice), a lockstep graph run (scripts/run_scenario.sh):
  its speed over the stepping alone, including start-up (launch to the last step), and for the
  whole script (analysis and shut-down included), the script's phases (start-up to the first
  step, stepping, shutdown to every node stopped, the bag's analysis, the interpreter's exit;
  from the run's ``logs/phases.json``) and the last step to the exit, the fraction of the raw floor's speed it
  reaches, the start-up to the first step, CPU seconds per simulated second of every node (while
  stepping; and over the process' life) and the controller's step time in the graph (median,
  p99; from the bag's /quad/controller/status);
- per mode, the same scenario in process (no ROS): the speed and the controller's step time
  (median, p99);
- with ``--realtime S``: a real-time PSMC run of S simulated seconds per scheduling priority of
  ``--rt-priorities`` (0: the normal scheduler; default: run_scenario.sh's own choice, SCHED_FIFO
  where allowed), its deadline misses, and where each step's time went
  (quad_psmc.analysis.deadlines, from the nodes' timing logs), with the hypervisor's steal time
  over the run; before them, 30 s of tools/wakeup_latency.py on the idle machine (how late it
  wakes a SCHED_FIFO thread: the floor no node can beat). The aim is judged on the last run.

The machine's load average is printed first and last: on a shared machine compare only ratios
measured within the same minute. ``--profile DIR`` leaves a cProfile of every node per run
(QUAD_PSMC_PROFILE_DIR); ``--keep DIR`` keeps the runs' folders (bags, logs, metrics).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RUN_ROOTS = {'': ROOT}   # label -> checkout whose scripts/run_scenario.sh a graph run uses (--before)
sys.path.insert(0, str(ROOT / 'src' / 'quad_psmc'))
from wakeup_latency import steal_s  # noqa: E402 - beside this script
NODES = ('plant', 'controller', 'trajectory', 'wind', 'recorder')
TICK = os.sysconf('SC_CLK_TCK')


# --- CPU of the graph's processes -------------------------------------------------------------------
def _proc_table() -> dict:
    """pid -> (parent pid, node name or None, CPU seconds so far)."""
    out = {}
    for p in os.listdir('/proc'):
        if not p.isdigit():
            continue
        try:
            with open(f'/proc/{p}/stat') as f:
                stat = f.read()
            with open(f'/proc/{p}/cmdline') as f:
                cmd = f.read().split('\0')
        except OSError:
            continue
        fields = stat.rsplit(')', 1)[1].split()
        out[int(p)] = (int(fields[1]), _node_name(p, cmd), (int(fields[11]) + int(fields[12])) / TICK)
    return out


def _node_name(pid: str, cmd) -> str | None:
    """The node a process runs: its name (``comm``, set by the runner for the nodes it forks), else
    its command line (``python -m quad_psmc.nodes.X_node``); ``runner``: the run_scenario process."""
    try:
        with open(f'/proc/{pid}/comm') as f:
            comm = f.read().strip()
    except OSError:
        comm = ''
    if comm in NODES:
        return comm
    if 'quad_psmc.cli.run_scenario' in cmd:
        return 'runner'
    for arg in cmd:
        base = os.path.basename(arg)
        if base in NODES or base == 'analyze':
            return base
        m = re.fullmatch(r'quad_psmc\.(?:nodes\.(\w+)_node|cli\.(analyze))', arg)
        if m:
            return m.group(1) or m.group(2)
    return None


class CpuSampler(threading.Thread):
    """Samples the CPU time of every node process below ``root_pid`` every ``period`` seconds."""

    def __init__(self, root_pid: int, period: float = 0.02):
        super().__init__(daemon=True)
        self.root, self.period = root_pid, period
        self.samples: dict[tuple[int, str], list[tuple[float, float]]] = {}
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            table, now = _proc_table(), time.time()
            family, grew = {self.root}, True
            while grew:
                grew = False
                for pid, (ppid, _, _) in table.items():
                    if ppid in family and pid not in family:
                        family.add(pid)
                        grew = True
            for pid in family:
                _, name, cpu = table.get(pid, (0, None, 0.0))
                if name:
                    self.samples.setdefault((pid, name), []).append((now, cpu))
            self.stop.wait(self.period)

    def cpu(self, name: str, t0: float, t1: float) -> tuple[float, float]:
        """(CPU seconds of node ``name`` between wall times t0 and t1, over its whole life)."""
        inside = life = 0.0
        for (_, n), s in self.samples.items():
            if n != name:
                continue
            life += s[-1][1]
            inside += _at(s, t1) - _at(s, t0)
        return inside, life


def _at(samples, t):
    """CPU at wall time t (linear between samples; the last sample after the process ended)."""
    prev = samples[0]
    for s in samples:
        if s[0] >= t:
            if s[0] == prev[0]:
                return s[1]
            return prev[1] + (s[1] - prev[1]) * (t - prev[0]) / (s[0] - prev[0])
        prev = s
    return samples[-1][1]


# --- the measurements ------------------------------------------------------------------------------
def floor(n: int) -> dict:
    r = subprocess.run([sys.executable, str(ROOT / 'tools' / 'roundtrip.py'), '--n', str(n), '--json'],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        sys.exit(f'benchmark: roundtrip failed: {r.stderr.strip()}')
    return json.loads(r.stdout.strip().splitlines()[-1])


def graph_run(scenario: str, mode: str, out: Path, extra=(), profile: Path | None = None,
              timing: Path | None = None, root: Path = ROOT) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if profile:
        env['QUAD_PSMC_PROFILE_DIR'] = str(profile)
    if timing:
        env['QUAD_PSMC_TIMING_DIR'] = str(timing)
    t0 = time.time()
    proc = subprocess.Popen([str(root / 'scripts' / 'run_scenario.sh'), scenario, mode, '--out', str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    sampler = CpuSampler(proc.pid)
    sampler.start()
    _, err = proc.communicate()
    t_end = time.time()
    sampler.stop.set()
    sampler.join()
    if proc.returncode != 0:
        sys.exit(f'benchmark: {mode} run failed: {err.strip()}')
    m = json.loads((out / 'metrics.json').read_text())
    first, wall = m['first_step_unix_s'], m['wall_time_s']
    sim = m['steps'] * 0.01
    cpu = {}
    for name in NODES + ('runner', 'analyze'):
        inside, life = sampler.cpu(name, first, first + wall)
        if life > 0:
            cpu[name] = (inside / sim, life / sim)
    ct = m.get('compute_time_ms') or {}
    last = first + wall
    try:   # a checkout from before the runner wrote its phases: start-up and stepping only
        ph = json.loads((out / 'logs' / 'phases.json').read_text())
    except OSError:
        ph = {}
    nan = math.nan
    phases = {'start-up': first - t0, 'stepping': wall, 'shutdown': ph.get('stopped', nan) - last,
              'analysis': ph.get('analysed', nan) - ph.get('stopped', nan),
              'stop and exit': t_end - ph.get('analysed', nan)}
    return {'speed': m['speed_x_realtime'], 'speed_with_startup': sim / (first + wall - t0),
            'speed_script': sim / (t_end - t0), 'startup': first - t0, 'sim': sim, 'cpu': cpu,
            'script_s': t_end - t0, 'last_step_to_exit_s': t_end - last, 'phases': phases,
            'forked_s': ph.get('forking', nan) - t0,
            'p50_ms': ct.get('p50'), 'p99_ms': ct.get('p99'), 'prmse_cm': m.get('prmse_cm'),
            'deadline_misses': m.get('deadline_misses'), 'steps': m['steps'], 'sched_priority': m.get('sched_priority')}


def in_process(scenario: str, mode: str) -> dict:
    import numpy as np
    from quad_psmc.controllers import make_controller
    from quad_psmc.core.simulation import run_scenario_in_process
    from quad_psmc.io.config import gain_set, quad_params
    from quad_psmc.io.scenario import load_scenario
    s = load_scenario(scenario)
    p = quad_params()
    ctrl = make_controller(mode, p, s['dt'], gain_set('tuned', mode))
    if hasattr(ctrl, 'warmup'):
        ctrl.warmup()
    t0 = time.perf_counter()
    r = run_scenario_in_process(s, ctrl, p)
    wall = time.perf_counter() - t0
    ms = np.asarray(r.compute_s) * 1e3
    return {'speed': s['duration'] / wall, 'p50_ms': float(np.median(ms)), 'p99_ms': float(np.percentile(ms, 99)),
            'prmse_cm': r.prmse_cm()}


def _load() -> str:
    la = os.getloadavg()
    n = os.cpu_count() or 1
    busy = ' -- UNDER LOAD: compare only ratios measured in the same minute' if la[0] > 0.5 * n else ''
    return f'load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {n} cores{busy}'


def _fmt_ms(v) -> str:
    return f'{v:.3f}' if isinstance(v, (int, float)) else '-'


def _print_run(mode, i, r, floor_speed):
    frac = f', {100 * r["speed"] / floor_speed:.0f} % of the floor' if floor_speed else ''
    sched = f'SCHED_FIFO {r["sched_priority"]}' if r.get('sched_priority') else 'normal scheduler'
    print(f'{mode:5s} run {i + 1} ({sched}): lockstep {r["speed"]:5.1f}x real time stepping{frac}; '
          f'{r["speed_with_startup"]:4.1f}x with start-up; {r["speed_script"]:4.1f}x whole script; '
          f'start-up to first step {r["startup"]:.2f} s; controller step in the graph p50 {_fmt_ms(r["p50_ms"])} / '
          f'p99 {_fmt_ms(r["p99_ms"])} ms; PRMSE {r["prmse_cm"]:.3f} cm')
    ph = ', '.join(f'{k} {v:.2f} s' for k, v in r['phases'].items())
    print(f'      whole script {r["script_s"]:.2f} s: {ph} (nodes forked at {r["forked_s"]:.2f} s); '
          f'last step to exit {r["last_step_to_exit_s"]:.2f} s')
    cpu = ', '.join(f'{n} {a:.3f} ({b:.3f})' for n, (a, b) in r['cpu'].items())
    total = sum(a for a, _ in r['cpu'].values())
    print(f'      CPU s per simulated s while stepping (whole life): {cpu}; graph total {total:.3f} '
          f'= {total * r["speed"]:.2f} cores busy')


#: the aims: (label, where the value comes from, comparison, bound, unit)
AIMS = (
    ('DSMC whole script, 30 s helix', ('graph', 'dsmc', 'speed_script'), '>=', 8.0, 'x'),
    ('NMPC whole script, 30 s helix', ('graph', 'nmpc', 'speed_script'), '>=', 5.0, 'x'),
    ('PSMC whole script, 30 s helix', ('graph', 'psmc', 'speed_script'), '>=', 5.0, 'x'),
    ('DSMC last step to exit', ('graph', 'dsmc', 'last_step_to_exit_s'), '<=', 0.3, ' s'),
    ('NMPC last step to exit', ('graph', 'nmpc', 'last_step_to_exit_s'), '<=', 0.3, ' s'),
    ('PSMC last step to exit', ('graph', 'psmc', 'last_step_to_exit_s'), '<=', 0.3, ' s'),
    ('DSMC lockstep stepping, 30 s helix', ('graph', 'dsmc', 'speed'), '>=', 15.0, 'x'),
    ('NMPC lockstep stepping, 30 s helix', ('graph', 'nmpc', 'speed'), '>=', 10.0, 'x'),
    ('PSMC lockstep stepping, 30 s helix', ('graph', 'psmc', 'speed'), '>=', 10.0, 'x'),
    ('NMPC step in process, median', ('inproc', 'nmpc', 'p50_ms'), '<=', 0.6, 'ms'),
    ('NMPC step in process, p99', ('inproc', 'nmpc', 'p99_ms'), '<=', 1.0, 'ms'),
    ('PSMC step in process, median', ('inproc', 'psmc', 'p50_ms'), '<=', 0.8, 'ms'),
    ('PSMC step in process, p99', ('inproc', 'psmc', 'p99_ms'), '<=', 1.5, 'ms'),
    ('NMPC step in the lockstep graph, p99', ('graph', 'nmpc', 'p99_ms'), '<=', 2.0, 'ms'),
    ('PSMC step in the lockstep graph, p99', ('graph', 'psmc', 'p99_ms'), '<=', 2.0, 'ms'),
    ('DSMC lockstep 30 s helix incl. start-up', ('graph', 'dsmc', 'speed_with_startup'), '>=', 10.0, 'x'),
    ('NMPC lockstep 30 s helix incl. start-up', ('graph', 'nmpc', 'speed_with_startup'), '>=', 5.0, 'x'),
    ('PSMC lockstep 30 s helix incl. start-up', ('graph', 'psmc', 'speed_with_startup'), '>=', 5.0, 'x'),
    ('PSMC real time 60 s, deadline misses', ('realtime', 'psmc', 'deadline_misses'), '<=', 0, ''),
    ('PSMC loop in process', ('inproc', 'psmc', 'speed'), '>=', 10.0, 'x'),
)


def print_aims(found: dict, scenario: str, realtime_s: float) -> None:
    """One line per aim this run measured: the value, the bound, met or not. The lockstep and
    whole-script aims are for the 30 s helix and the real-time one for 60 s: other runs skip them."""
    print('aims, from the numbers above (median over repeats):')
    for label, (kind, mode, key), op, bound, unit in AIMS:
        if kind == 'graph' and ('lockstep' in label or 'helix' in label) and scenario != 'helix':
            continue
        if kind == 'realtime' and realtime_s < 60:
            continue
        vals = [r[key] for r in found.get((kind, mode), []) if isinstance(r.get(key), (int, float))]
        if not vals:
            continue
        v = statistics.median(vals)
        met = v <= bound if op == '<=' else v >= bound
        shown = f'{v:.0f}' if key == 'deadline_misses' else f'{v:.3f}' if unit == 'ms' else \
            f'{v:.2f}' if unit == ' s' else f'{v:.1f}'
        u = ' ms' if unit == 'ms' else unit
        print(f'  {label}: {shown}{u} (aim {op} {bound:g}{u}) -> {"met" if met else "NOT met"}')


def print_ratios(mode: str, before: list, after: list) -> None:
    """Medians of the --before runs and of this checkout's, and their ratios (after / before)."""
    def med(runs, f):
        vals = [f(r) for r in runs]
        vals = [v for v in vals if isinstance(v, (int, float)) and math.isfinite(v)]
        return statistics.median(vals) if vals else math.nan
    rows = (('whole script s', lambda r: r['script_s']), ('start-up s', lambda r: r['startup']),
            ('stepping x', lambda r: r['speed']), ('last step to exit s', lambda r: r['last_step_to_exit_s']),
            ('graph CPU s per sim s', lambda r: sum(a for a, _ in r['cpu'].values())),
            ('run CPU s per sim s (whole life)', lambda r: sum(b for _, b in r['cpu'].values())))
    parts = []
    for name, f in rows:
        b, a = med(before, f), med(after, f)
        parts.append(f'{name} {b:.2f} -> {a:.2f} ({a / b:.2f}x)' if b else f'{name} {b:.2f} -> {a:.2f}')
    print(f'{mode:5s} before -> after, medians of {len(before)} / {len(after)}: ' + '; '.join(parts))


def wakeup_probe(seconds: float) -> None:
    """How late the idle machine wakes a SCHED_FIFO thread (tools/wakeup_latency.py)."""
    from quad_psmc.ros.scheduling import DEFAULT_PRIORITY, fifo_refused
    prio = DEFAULT_PRIORITY if fifo_refused(DEFAULT_PRIORITY) is None else 0
    r = subprocess.run([sys.executable, str(ROOT / 'tools' / 'wakeup_latency.py'), '--seconds', str(seconds),
                        '--priority', str(prio)], capture_output=True, text=True)
    if r.returncode != 0:
        print(f'wake-up probe failed: {r.stderr.strip()}')
        return
    p = json.loads(r.stdout.strip().splitlines()[-1])
    sched = f'SCHED_FIFO {prio}' if prio else 'the normal scheduler'
    print(f'machine wake-up latency, idle ({sched}, 1 kHz, {len(p["processes"])} processes x {seconds:g} s): '
          f'max {p["max_ms"]:.2f} ms, {p["over_5ms"]} wake-ups over 5 ms, {p["over_8ms"]} over 8 ms; '
          f'steal {p["steal_ms"]:.0f} ms')


def realtime_run(seconds: float, keep: Path, priority: str, index: int = 1) -> dict:
    scen = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'helix.yaml').read_text())
    scen['duration'] = float(seconds)
    f = keep / 'helix_realtime.yaml'
    f.write_text(yaml.safe_dump(scen))
    name = f'realtime-psmc-{index}-prio-{priority}'
    extra = ('--realtime',) + (() if priority == 'default' else ('--rt-priority', priority))
    steal0 = steal_s()
    r = graph_run(str(f), 'psmc', keep / name, extra, timing=keep / f'{name}.timing')
    r['steal_ms'] = (steal_s() - steal0) * 1e3
    r['timing'] = keep / f'{name}.timing'
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--modes', default='dsmc,nmpc,psmc', help='comma-separated (default dsmc,nmpc,psmc)')
    ap.add_argument('--repeat', type=int, default=1, help='graph runs per mode (default 1)')
    ap.add_argument('--scenario', default='helix')
    ap.add_argument('--floor-n', type=int, default=2000, help='round trips of the floor measurement')
    ap.add_argument('--no-floor', action='store_true')
    ap.add_argument('--no-in-process', action='store_true')
    ap.add_argument('--realtime', type=float, default=0.0, metavar='S',
                    help='also a real-time PSMC helix of S simulated seconds (deadline misses)')
    ap.add_argument('--lockstep-priorities', default='default', metavar='LIST',
                    help="lockstep runs' --rt-priority, comma-separated, alternating within each repeat; the "
                         "aims use the last (default: 'default', run_scenario.sh's choice)")
    ap.add_argument('--rt-priorities', default='0,default', metavar='LIST',
                    help="real-time runs' --rt-priority, comma-separated; 'default': run_scenario.sh's choice "
                         "(default 0,default)")
    ap.add_argument('--profile', type=Path, help='leave a cProfile of every node in DIR/<mode>-<run>/')
    ap.add_argument('--keep', type=Path, help='keep the run folders in DIR')
    ap.add_argument('--before', type=Path, metavar='CHECKOUT',
                    help='also run every graph run with the run_scenario.sh of this other built checkout '
                         '(e.g. an earlier commit), alternating with this one, and print the ratios')
    args = ap.parse_args()
    if args.before is not None:
        if not (args.before / 'scripts' / 'run_scenario.sh').is_file():
            sys.exit(f'benchmark: --before {args.before}: no scripts/run_scenario.sh there')
        RUN_ROOTS.clear()
        RUN_ROOTS.update({'before': args.before.resolve(), '': ROOT})
    modes = [m for m in args.modes.split(',') if m]
    for opt, val in (('--rt-priorities', args.rt_priorities), ('--lockstep-priorities', args.lockstep_priorities)):
        bad = [p for p in val.split(',') if p != 'default' and not (p.isdigit() and int(p) <= 98)]
        if bad:
            sys.exit(f"benchmark: {opt} takes 'default' or integers 0..98, not {', '.join(bad)}")
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    print(f'# quad_psmc benchmark, {args.scenario}, {time.strftime("%Y-%m-%d %H:%M")}, {_load()}')
    floor_speed = None
    found: dict = {}
    if not args.no_floor:
        fl = floor(args.floor_n)
        for w, r in fl.items():
            print(f'round-trip floor, {w:5s}: median {r["median_ms"]:.3f} ms (p10 {r["p10_ms"]:.3f}, '
                  f'p90 {r["p90_ms"]:.3f}), CPU {r["cpu_ms"]:.3f} ms per round trip '
                  f'-> {10.0 / r["median_ms"]:.0f}x real time')
        floor_speed = 10.0 / fl['raw']['median_ms']
    with tempfile.TemporaryDirectory() as tmp:
        keep = args.keep or Path(tmp)
        keep.mkdir(parents=True, exist_ok=True)
        lock_prios = args.lockstep_priorities.split(',')
        for mode in modes:
            by_prio = {p: [] for p in lock_prios}
            before = []
            for i in range(args.repeat):     # priorities (and checkouts) alternate within a repeat
                for prio in lock_prios:
                    for label, root in RUN_ROOTS.items():
                        tag = f'{mode}-{i + 1}' + (f'-prio-{prio}' if len(lock_prios) > 1 else '') + \
                            (f'-{label}' if label else '')
                        prof = args.profile / tag if args.profile else None
                        extra = () if prio == 'default' else ('--rt-priority', prio)
                        r = graph_run(args.scenario, mode, keep / tag, extra, profile=prof, root=root)
                        (before if label else by_prio[prio]).append(r)
                        _print_run(mode + (f' ({label})' if label else ''), i, r, floor_speed)
            if before:
                print_ratios(mode, before, by_prio[lock_prios[-1]])
            runs = by_prio[lock_prios[-1]]
            found[('graph', mode)] = runs
            for prio, rs in by_prio.items():
                if args.repeat > 1 or len(lock_prios) > 1:
                    med = statistics.median(r['speed'] for r in rs)
                    print(f'{mode:5s} median of {len(rs)} at --rt-priority {prio}: {med:.1f}x stepping, '
                          f'{statistics.median(r["speed_with_startup"] for r in rs):.1f}x with start-up, '
                          f'start-up {statistics.median(r["startup"] for r in rs):.2f} s, controller step p99 '
                          f'{_fmt_ms(statistics.median(r["p99_ms"] for r in rs))} ms')
            if not args.no_in_process:
                ip = in_process(args.scenario, mode)
                found[('inproc', mode)] = [ip]
                print(f'{mode:5s} in process (no ROS): {ip["speed"]:5.1f}x real time, controller step p50 '
                      f'{ip["p50_ms"]:.3f} / p99 {ip["p99_ms"]:.3f} ms, PRMSE {ip["prmse_cm"]:.3f} cm')
        if args.realtime > 0:
            wakeup_probe(30.0)
        for i, prio in enumerate(args.rt_priorities.split(',') if args.realtime > 0 else []):
            r = realtime_run(args.realtime, keep, prio, i + 1)
            found[('realtime', 'psmc')] = [r]
            sched = f'SCHED_FIFO {r["sched_priority"]}' if r['sched_priority'] else 'the normal scheduler'
            print(f'real time psmc {args.realtime:g} s, --rt-priority {prio} ({sched}): {r["deadline_misses"]} '
                  f'deadline misses of {r["steps"]} steps, controller step p50 {_fmt_ms(r["p50_ms"])} / '
                  f'p99 {_fmt_ms(r["p99_ms"])} ms; steal {r["steal_ms"]:.0f} ms')
            from quad_psmc.analysis.deadlines import TimingError, deadline_report, format_report
            try:   # where the misses' time went (plant and controller timing logs, one clock)
                print('\n'.join('  ' + line for line in format_report(deadline_report(r['timing'])).splitlines()))
            except TimingError as exc:
                print(f'  (no timing breakdown: {exc})')
    print_aims(found, args.scenario, args.realtime)
    print(f'# done, {_load()}')


if __name__ == '__main__':
    main()

#!/usr/bin/env python3
"""CPU time per simulated step of each node of one graph run (read from /proc while it runs).

    source scripts/env.sh && python tools/measure_node_cpu.py [SCENARIO] [MODE] [--runs N]

Runs ``scripts/run_scenario.sh SCENARIO MODE`` (default: helix dsmc) into a temporary folder,
samples utime+stime of every node every 50 ms until it exits, and prints per node the CPU
milliseconds per step from the plant's first step to the end (start-up excluded: the baseline is
taken when the plant logs "graph ready") and its share of the plant's (a ratio that survives a
busy machine better than the absolute numbers).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = ('plant', 'controller', 'trajectory', 'recorder', 'wind')
TCK = os.sysconf('SC_CLK_TCK')


def _cpu_s(pid: int) -> float | None:
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(')') + 2:].split()
    return (int(fields[11]) + int(fields[12])) / TCK


def _pids(out: Path) -> dict:
    """node -> pid, from the pid files the runner writes (OUT/logs/NODE.pid)."""
    found = {}
    for node in NODES:
        try:
            found[node] = int((out / 'logs' / f'{node}.pid').read_text())
        except (OSError, ValueError):
            pass
    return found


def measure(scenario: str, mode: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        p = subprocess.Popen([str(ROOT / 'scripts' / 'run_scenario.sh'), scenario, mode, '--out', str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        cpu: dict[str, float] = {}
        base: dict[str, float] | None = None
        pids: dict[str, int] = {}
        log = out / 'logs' / 'plant.log'
        while p.poll() is None:
            if base is None:
                pids.update(_pids(out))
            for node, pid in pids.items():
                c = _cpu_s(pid)
                if c is not None:
                    cpu[node] = c
            if base is None and log.is_file() and 'graph ready' in log.read_text(errors='replace'):
                base = dict(cpu)
            time.sleep(0.05)
        _, err = p.communicate()
        if p.returncode != 0:
            raise SystemExit(f'run failed: {err.strip()}')
        m = json.loads((out / 'metrics.json').read_text())
    steps = m['steps']
    base = base or {}
    return {node: 1e3 * (c - base.get(node, 0.0)) / steps for node, c in cpu.items()} | {'_steps': steps,
                                                                   '_speed': m.get('speed_x_realtime')}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('scenario', nargs='?', default='helix')
    ap.add_argument('mode', nargs='?', default='dsmc')
    ap.add_argument('--runs', type=int, default=1)
    args = ap.parse_args(argv)
    for i in range(args.runs):
        r = measure(args.scenario, args.mode)
        plant = r.get('plant') or float('nan')
        parts = [f'{n} {r[n]:.3f} ms ({r[n] / plant:.2f}x plant)' for n in NODES if n in r]
        print(f'run {i + 1}: {r["_steps"]} steps, {r["_speed"]:.1f}x real time; CPU per step: ' + ', '.join(parts))
    return 0


if __name__ == '__main__':
    sys.exit(main())

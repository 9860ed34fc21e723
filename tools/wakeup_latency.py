#!/usr/bin/env python3
"""How late this machine wakes a sleeping thread: the floor under any real-time run here.

    python tools/wakeup_latency.py [--seconds 30] [--priority 40] [--processes 2] [--period-ms 1]

Like cyclictest: each of ``--processes`` processes (one per core by default) sleeps to an absolute
1 kHz schedule and notes how late it woke; with ``--priority N`` > 0 on SCHED_FIFO, so that no
other process of the machine can delay it (only the kernel, and on a virtual machine the
hypervisor: its "steal" time, read from /proc/stat over the run, is printed beside). Prints one
line per process and, last, one JSON line for scripts (tools/benchmark.py --realtime).
A wake-up later than the controller's slack (a 10 ms period less a 2 ms step) is a deadline
miss no code in the graph can prevent.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'src' / 'quad_psmc'))
from quad_psmc.ros.scheduling import fifo_refused  # noqa: E402 - no ROS import

TICK = os.sysconf('SC_CLK_TCK')


def steal_s() -> float:
    """The machine's accumulated steal time (s): CPU time the hypervisor gave to others."""
    with open('/proc/stat') as f:
        fields = f.readline().split()
    return int(fields[8]) / TICK if len(fields) > 8 else 0.0


def probe(args) -> dict:
    seconds, priority, period = args
    if priority > 0:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    late = []
    t_end = time.monotonic() + seconds
    due = time.monotonic()
    while True:
        due += period
        rest = due - time.monotonic()
        if rest > 0:
            time.sleep(rest)
        now = time.monotonic()
        late.append(now - due)
        if now > t_end:
            break
    late.sort()
    n = len(late)
    return {'wakeups': n, 'p50_ms': late[n // 2] * 1e3, 'p99_ms': late[int(n * 0.99)] * 1e3,
            'max_ms': late[-1] * 1e3, 'over_5ms': sum(1 for v in late if v > 0.005),
            'over_8ms': sum(1 for v in late if v > 0.008)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=30.0)
    ap.add_argument('--priority', type=int, default=40, help='SCHED_FIFO priority (0: the normal scheduler)')
    ap.add_argument('--processes', type=int, default=os.cpu_count() or 1)
    ap.add_argument('--period-ms', type=float, default=1.0)
    a = ap.parse_args()
    if a.seconds <= 0 or a.period_ms <= 0 or a.processes < 1 or not 0 <= a.priority <= 98:
        sys.exit('wakeup_latency: --seconds, --period-ms and --processes must be positive, --priority 0..98')
    why = fifo_refused(a.priority) if a.priority > 0 else None
    if why:
        sys.exit(f'wakeup_latency: {why}; try --priority 0')
    s0 = steal_s()
    with Pool(a.processes) as pool:
        res = pool.map(probe, [(a.seconds, a.priority, a.period_ms / 1e3)] * a.processes)
    steal = steal_s() - s0
    sched = f'SCHED_FIFO {a.priority}' if a.priority else 'normal scheduler'
    for i, r in enumerate(res):
        print(f'process {i + 1} ({sched}, {a.period_ms:g} ms period, {a.seconds:g} s): late p50 {r["p50_ms"]:.3f} / '
              f'p99 {r["p99_ms"]:.3f} / max {r["max_ms"]:.3f} ms; {r["over_5ms"]} wake-ups over 5 ms, '
              f'{r["over_8ms"]} over 8 ms')
    print(f'steal time over the probe: {steal * 1e3:.0f} ms')
    print(json.dumps({'priority': a.priority, 'seconds': a.seconds, 'steal_ms': steal * 1e3,
                      'max_ms': max(r['max_ms'] for r in res), 'over_5ms': sum(r['over_5ms'] for r in res),
                      'over_8ms': sum(r['over_8ms'] for r in res), 'processes': res}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

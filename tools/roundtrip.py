#!/usr/bin/env python3
"""The lockstep's floor: one PoseStamped -> WrenchStamped round trip between two rclpy processes.

    python tools/roundtrip.py [--n 2000] [--warmup 200] [--wire typed|raw|both] [--json]

A 'ping' process publishes a PoseStamped stamped k and waits for the WrenchStamped stamped k that
a 'pong' process (started by this script) answers it with: the smallest possible lockstep step
between the plant and the controller, with this project's QoS and executor and no work at all.
``typed``: rclpy message objects both ways (what a plain rclpy node does); ``raw``: the bytes
(serialized CDR) both ways, as quad_psmc's nodes publish and take them. Loopback only
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); a ROS_DOMAIN_ID of its own in 190..199, claimed
like run_scenario.sh claims one (a lock in /tmp/quad_psmc-domains). Bounded: ``--n`` round
trips after ``--warmup``, and at most ``--timeout`` seconds.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCKS = Path('/tmp/quad_psmc-domains')
DOMAINS = range(190, 200)
PING, PONG = '/roundtrip/pose', '/roundtrip/wrench'


def claim_domain() -> tuple[int, Path]:
    LOCKS.mkdir(parents=True, exist_ok=True)
    for i in DOMAINS:
        lock = LOCKS / str(i)
        for _ in range(2):
            try:
                lock.mkdir()
            except FileExistsError:
                try:
                    owner = int((lock / 'pid').read_text())
                    os.kill(owner, 0)
                    break           # held by a live process
                except (OSError, ValueError):
                    shutil.rmtree(lock, ignore_errors=True)   # stale: its owner is gone
                    continue
            (lock / 'pid').write_text(str(os.getpid()))
            return i, lock
    sys.exit('roundtrip: no free ROS_DOMAIN_ID in 190..199 (see /tmp/quad_psmc-domains)')


def _setup(name):
    import rclpy
    sys.path.insert(0, str(ROOT / 'src' / 'quad_psmc'))
    from quad_psmc.ros.node_main import make_executor
    from quad_psmc.ros.qos import STEP_QOS
    rclpy.init()
    node = rclpy.create_node(name)
    ex = make_executor()
    ex.add_node(node)
    return rclpy, node, ex, STEP_QOS


#: what the ping side measured so far, and how main prints it (a hung clean-up prints it too)
DONE: dict = {}
REPORT = {'print': None}


def _close(node, ex, rclpy, who: str, result: dict | None = None) -> None:
    """Destroy the node and shut rclpy down, but never hang there: rclpy's clean-up with the
    EventsExecutor was seen spinning for minutes after a measurement. After 10 s the process
    prints what it has measured (the ping side) and exits."""
    def hung():
        print(f'roundtrip: note: rclpy clean-up of the {who} side hung for 10 s; exiting', file=sys.stderr, flush=True)
        if result is not None and REPORT['print'] is not None:
            REPORT['print']({**DONE, result['wire']: result})
        sys.stdout.flush()
        os._exit(0)
    guard = threading.Timer(10.0, hung)
    guard.daemon = True
    guard.start()
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    guard.cancel()


def pong(wire: str, limit: float):
    """Answer every pose with a wrench of the same stamp until the ping side says stop."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    rclpy, node, ex, qos = _setup('roundtrip_pong')
    pub = node.create_publisher(WrenchStamped, PONG, qos)
    state = {'stop': False, 'n': 0, 'cpu0': None}

    def count():
        if state['cpu0'] is None:
            state['cpu0'] = _cpu()
        state['n'] += 1
    if wire == 'raw':
        from quad_psmc.ros.wire import stamp_ns, wrench

        def cb(data):
            count()
            ns = stamp_ns(data)
            if ns < 0:
                state['stop'] = True
            pub.publish(wrench(ns, (1.0, 0.0, 0.0, 0.0)))
        node.create_subscription(PoseStamped, PING, cb, qos, raw=True)
    else:
        def cb(m):
            count()
            if m.header.stamp.sec < 0:
                state['stop'] = True
            w = WrenchStamped()
            w.header.stamp = m.header.stamp
            w.header.frame_id = 'base_link'
            w.wrench.force.z = 1.0
            pub.publish(w)
        node.create_subscription(PoseStamped, PING, cb, qos)
    t0 = time.monotonic()
    while not state['stop'] and time.monotonic() - t0 < limit:
        ex.spin_once(timeout_sec=0.1)
    cpu = _cpu() - state['cpu0'] if state['cpu0'] is not None else 0.0
    print(json.dumps({'cpu_s': cpu, 'n': state['n']}), flush=True)
    _close(node, ex, rclpy, 'pong')


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)   # every thread of the process (DDS's too)
    return r.ru_utime + r.ru_stime


def ping(wire: str, n: int, warmup: int, limit: float) -> dict:
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    rclpy, node, ex, qos = _setup('roundtrip_ping')
    pub = node.create_publisher(PoseStamped, PING, qos)
    got = set()
    if wire == 'raw':
        from quad_psmc.ros.wire import POSE, stamp_ns
        node.create_subscription(WrenchStamped, PONG, lambda d: got.add(stamp_ns(d)), qos, raw=True)

        def send(k):
            pub.publish(POSE.encode(k, (0.0, 0.0, float(k), 0.0, 0.0, 0.0, 1.0)))
    else:
        node.create_subscription(WrenchStamped, PONG, lambda m: got.add(m.header.stamp.nanosec), qos)

        def send(k):
            m = PoseStamped()
            m.header.stamp.nanosec = k
            m.header.frame_id = 'world'
            m.pose.position.z = float(k)
            m.pose.orientation.w = 1.0
            pub.publish(m)
    t_end = time.monotonic() + limit
    while pub.get_subscription_count() == 0 or node.count_publishers(PONG) == 0:
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > t_end:
            raise SystemExit('roundtrip: the pong process never matched')
    times = []
    for k in range(1, warmup + n + 1):
        if k == warmup + 1:
            cpu0 = _cpu()
        t0 = time.perf_counter()
        send(k)
        while k not in got:
            ex.spin_once(timeout_sec=0.5)
            if time.monotonic() > t_end:
                raise SystemExit(f'roundtrip: no answer to round trip {k} within {limit:g} s')
        got.discard(k)
        if k > warmup:
            times.append(time.perf_counter() - t0)
    cpu = _cpu() - cpu0
    if wire == 'raw':
        pub.publish(POSE.encode(-1, (0.0,) * 7))
    else:
        m = PoseStamped()
        m.header.stamp.sec = -1
        pub.publish(m)
    times.sort()
    ms = [t * 1e3 for t in times]
    out = {'wire': wire, 'n': n, 'ping_cpu_ms': 1e3 * cpu / n, 'median_ms': statistics.median(ms),
           'mean_ms': statistics.fmean(ms),
           'p10_ms': ms[len(ms) // 10], 'p90_ms': ms[(9 * len(ms)) // 10], 'p99_ms': ms[(99 * len(ms)) // 100],
           'pong_cpu_ms': math.nan, 'cpu_ms': math.nan}
    _close(node, ex, rclpy, 'ping', out)
    return out


def measure(wire: str, n: int, warmup: int, limit: float) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, __file__, '--role', 'pong', '--wire', wire, '--timeout', str(limit)],
                            env=env, stdout=subprocess.PIPE, text=True)
    try:
        out = ping(wire, n, warmup, limit)
    finally:
        try:
            text, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.terminate()
            text, _ = proc.communicate(timeout=5)
    pong_side = json.loads(text.strip().splitlines()[-1]) if text.strip() else {'cpu_s': float('nan'), 'n': 1}
    out['pong_cpu_ms'] = 1e3 * pong_side['cpu_s'] / max(pong_side['n'], 1)
    out['cpu_ms'] = out['ping_cpu_ms'] + out['pong_cpu_ms']
    DONE[wire] = out
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--n', type=int, default=2000, help='round trips measured (default 2000)')
    ap.add_argument('--warmup', type=int, default=200, help='round trips before measuring (default 200)')
    ap.add_argument('--wire', choices=('typed', 'raw', 'both'), default='both')
    ap.add_argument('--timeout', type=float, default=60.0, help='seconds at most per measurement')
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--role', choices=('ping', 'pong'), default='ping', help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if args.role == 'pong':
        pong(args.wire, args.timeout)
        return
    domain, lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    REPORT['print'] = lambda out: _print(out, domain, args.json)
    try:
        wires = ('typed', 'raw') if args.wire == 'both' else (args.wire,)
        out = {w: measure(w, args.n, args.warmup, args.timeout) for w in wires}
    finally:
        shutil.rmtree(lock, ignore_errors=True)
    _print(out, domain, args.json)


def _print(out: dict, domain: int, as_json: bool) -> None:
    if as_json:
        print(json.dumps(out))
        return
    for w, r in out.items():
        print(f'{w:5s} round trip (PoseStamped -> WrenchStamped, 2 processes, ROS_DOMAIN_ID {domain}): '
              f'median {r["median_ms"]:.3f} ms, p10 {r["p10_ms"]:.3f}, p90 {r["p90_ms"]:.3f}, p99 {r["p99_ms"]:.3f} '
              f'({r["n"]} round trips); CPU per round trip {r["cpu_ms"]:.3f} ms (ping {r["ping_cpu_ms"]:.3f}, '
              f'pong {r["pong_cpu_ms"]:.3f}) -> at most {10.0 / r["median_ms"]:.1f}x real time at 100 Hz')


if __name__ == '__main__':
    main()

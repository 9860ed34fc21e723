#!/usr/bin/env python3
"""How long does ``analyze`` take on a 60 s bag? Writes a synthetic bag shaped like a run's
(6000 steps at 10 ms, the ten topics run_scenario.sh records, MCAP and sqlite3) and times the
analysis in-process (read + metrics) and as the command (``python -m quad_psmc.cli.analyze``,
interpreter start-up included).

    source scripts/env.sh && python scripts/benchmark_analyze.py [--duration 60] [--keep DIR]
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_run_bag(path: Path, duration: float = 60.0, dt: float = 0.01, storage: str = 'mcap') -> int:
    """A bag with every contract topic, one message per step (a helix flown with small errors)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from quad_psmc.io import topics as T
    from quad_psmc.core.model import quaternion_from_euler
    ts = get_typestore(Stores.ROS2_JAZZY)
    M = ts.types
    V3, Time = M['geometry_msgs/msg/Vector3'], M['builtin_interfaces/msg/Time']

    def header(ns, frame='world'):
        return M['std_msgs/msg/Header'](stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    def pose(ns, p, e):
        q = quaternion_from_euler(*e)
        return M['geometry_msgs/msg/PoseStamped'](header=header(ns), pose=M['geometry_msgs/msg/Pose'](
            position=M['geometry_msgs/msg/Point'](x=p[0], y=p[1], z=p[2]),
            orientation=M['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])))

    def twist(ns, a, b):
        return M['geometry_msgs/msg/TwistStamped'](header=header(ns), twist=M['geometry_msgs/msg/Twist'](
            linear=V3(x=a[0], y=a[1], z=a[2]), angular=V3(x=b[0], y=b[1], z=b[2])))

    def wrench(ns, u):
        W = M['geometry_msgs/msg/Wrench']
        return M['geometry_msgs/msg/WrenchStamped'](header=header(ns, 'base_link'), wrench=W(
            force=V3(x=0.0, y=0.0, z=u[0]), torque=V3(x=u[1], y=u[2], z=u[3])))

    def diag(ns, name, message, values):
        KV = M['diagnostic_msgs/msg/KeyValue']
        st = M['diagnostic_msgs/msg/DiagnosticStatus'](level=0, name=name, message=message, hardware_id='quad_psmc',
                                                       values=[KV(key=k, value=str(v)) for k, v in values.items()])
        return M['diagnostic_msgs/msg/DiagnosticArray'](header=header(ns), status=[st])

    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    n = int(round(duration / dt))
    count = 0
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, typ, typestore=ts) for t, typ in T.BAG_TOPICS.items()}

        def put(topic, ns, msg):
            nonlocal count
            w.write(conns[topic], ns, ts.serialize_cdr(msg, T.BAG_TOPICS[topic]))
            count += 1
        for k in range(n + 1):
            ns = k * int(dt * 1e9)
            t = k * dt
            ref = (math.cos(0.4 * t), math.sin(0.4 * t), 0.05 * t)
            pos = (ref[0] + 0.01 * math.sin(3 * t), ref[1], ref[2])
            eul = (0.01 * math.sin(t), -0.01 * math.cos(t), 0.4 * t % (2 * math.pi) - math.pi)
            u = (4.77 + 0.1 * math.sin(t), 0.01 * math.sin(2 * t), 0.01 * math.cos(2 * t), 0.001)
            put(T.CLOCK, ns, M['rosgraph_msgs/msg/Clock'](clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))
            put(T.POSE, ns, pose(ns, pos, eul))
            put(T.TWIST, ns, twist(ns, (0.1, 0.2, 0.05), (0.0, 0.01, 0.02)))
            put(T.REF_POSE, ns, pose(ns, ref, (0.0, 0.0, eul[2])))
            put(T.CMD, ns, wrench(ns, u))
            put(T.WIND, ns, twist(ns, (0.5 * math.sin(t), 0.2, 0.1), (0.01, 0.02, 0.03)))
            put(T.ATT_REF, ns, M['geometry_msgs/msg/Vector3Stamped'](header=header(ns), vector=V3(
                x=eul[0] + 0.001, y=eul[1], z=eul[2])))
            if k < n:
                put(T.APPLIED, ns, wrench(ns, u))
            put(T.CTRL_STATUS, ns, diag(ns, 'controller', 'dsmc', {
                'mode': 'dsmc', 'compute_time_ms': 0.2 + 0.01 * (k % 7), 'safe_holds': 0, 'saturated': False}))
        put(T.RUN_STATUS, n * int(dt * 1e9), diag(n * int(dt * 1e9), 'plant', 'finished', {
            'steps': n, 'sim_time_s': duration, 'deadline_misses': 0}))
    return count


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=60.0, help='simulated seconds of the synthetic bag')
    ap.add_argument('--repeat', type=int, default=3, help='timed repetitions (the best is reported)')
    ap.add_argument('--keep', metavar='DIR', help='write the bags into DIR (kept) instead of a temporary folder')
    args = ap.parse_args(argv)
    from quad_psmc.analysis.analyze import analyze_bag
    tmp = tempfile.TemporaryDirectory() if not args.keep else None
    base = Path(args.keep or tmp.name)
    base.mkdir(parents=True, exist_ok=True)
    results = {}
    for storage in ('mcap', 'sqlite3'):
        bag = base / f'bench_{storage}'
        if bag.exists():
            import shutil
            shutil.rmtree(bag)
        t0 = time.perf_counter()
        n = write_run_bag(bag, args.duration, storage=storage)
        t_write = time.perf_counter() - t0
        best = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            m = analyze_bag(bag)
            best = min(best, time.perf_counter() - t0)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.analyze', str(bag), '--quiet'],
                           capture_output=True,
                           text=True)
        t_cli = time.perf_counter() - t0
        if r.returncode != 0:
            print(r.stderr, file=sys.stderr)
            return 1
        results[storage] = (best, t_cli)
        print(f'{storage:8s} {args.duration:g} s bag: {m["steps"]} steps, {n} messages ({t_write:.1f} s to write); '
              f'analyze in-process {best:.3f} s, command {t_cli:.3f} s (incl. interpreter start)')
    worst = max(v for pair in results.values() for v in pair)
    print(f'worst: {worst:.3f} s ({"within" if worst < 2.0 else "OVER"} the 2 s budget)')
    if tmp:
        tmp.cleanup()
    return 0 if worst < 2.0 else 1


if __name__ == '__main__':
    sys.exit(main())

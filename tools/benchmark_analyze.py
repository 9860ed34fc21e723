#!/usr/bin/env python3
"""How long does ``analyze`` take on a 60 s bag? Writes a synthetic bag shaped like a run's
(6000 steps at 10 ms, the ten topics run_scenario.sh records) as the recorder writes it (MCAP,
0.2 s chunks, every CRC checked on reading), with zstd chunks, and with rosbags (sqlite3; MCAP
without CRCs, as older bags) and times the analysis in-process (read + metrics) and as the
command (``python -m quad_psmc.cli.analyze``, interpreter start-up included).

    source scripts/env.sh && python tools/benchmark_analyze.py [--duration 60] [--keep DIR]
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


def run_messages(duration: float = 60.0, dt: float = 0.01, lead: int = 50):
    """(topic, stamp ns, serialized bytes) of a run, in the order the recorder receives them:
    every contract topic once per step (a helix flown with small errors), trajectory and wind
    ``lead`` steps ahead, the applied wrench one step late, the run status at the end."""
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

    def ser(topic, msg):
        return bytes(ts.serialize_cdr(msg, T.BAG_TOPICS[topic]))

    n = int(round(duration / dt))
    dt_ns = int(round(dt * 1e9))

    def ref_at(k):
        t = k * dt
        return (math.cos(0.4 * t), math.sin(0.4 * t), 0.05 * t), 0.4 * t % (2 * math.pi) - math.pi

    def u_at(t):
        return (4.77 + 0.1 * math.sin(t), 0.01 * math.sin(2 * t), 0.01 * math.cos(2 * t), 0.001)

    def ahead(k):
        ns = k * dt_ns
        t = k * dt
        ref, yaw = ref_at(k)
        yield T.REF_POSE, ns, ser(T.REF_POSE, pose(ns, ref, (0.0, 0.0, yaw)))
        yield T.WIND, ns, ser(T.WIND, twist(ns, (0.5 * math.sin(t), 0.2, 0.1), (0.01, 0.02, 0.03)))
    for k in range(min(lead, n + 1)):
        yield from ahead(k)
    for k in range(n + 1):
        ns = k * dt_ns
        t = k * dt
        if k + lead <= n:
            yield from ahead(k + lead)
        ref, yaw = ref_at(k)
        pos = (ref[0] + 0.01 * math.sin(3 * t), ref[1], ref[2])
        eul = (0.01 * math.sin(t), -0.01 * math.cos(t), yaw)
        u = u_at(t)
        yield T.POSE, ns, ser(T.POSE, pose(ns, pos, eul))
        yield T.TWIST, ns, ser(T.TWIST, twist(ns, (0.1, 0.2, 0.05), (0.0, 0.01, 0.02)))
        yield T.CLOCK, ns, ser(T.CLOCK, M['rosgraph_msgs/msg/Clock'](clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))
        if k > 0:   # the previous step's applied wrench goes out with this step's state
            yield T.APPLIED, ns - dt_ns, ser(T.APPLIED, wrench(ns - dt_ns, u_at(t - dt)))
        yield T.CMD, ns, ser(T.CMD, wrench(ns, u))
        yield T.ATT_REF, ns, ser(T.ATT_REF, M['geometry_msgs/msg/Vector3Stamped'](header=header(ns), vector=V3(
            x=eul[0] + 0.001, y=eul[1], z=eul[2])))
        yield T.CTRL_STATUS, ns, ser(T.CTRL_STATUS, diag(ns, 'controller', 'dsmc', {
            'mode': 'dsmc', 'compute_time_ms': 0.2 + 0.01 * (k % 7), 'safe_holds': 0, 'saturated': False}))
    yield T.RUN_STATUS, n * dt_ns, ser(T.RUN_STATUS, diag(n * dt_ns, 'plant', 'finished', {
        'steps': n, 'sim_time_s': duration, 'deadline_misses': 0}))


def write_run_bag(path: Path, duration: float = 60.0, dt: float = 0.01, storage: str = 'mcap', **writer) -> int:
    """A bag with every contract topic, one message per step. ``storage``: 'mcap' (the recorder's
    writer: chunked, CRC-checked, time-ordered; ``writer`` options such as compression go to it),
    'sqlite3' or 'mcap-rosbags' (rosbags' writers, as older quad_psmc bags and other tools)."""
    from quad_psmc.io import topics as T
    count = 0
    if storage == 'mcap':
        from quad_psmc.io.bag_writer import BagWriter
        from quad_psmc.io.rosbag2_meta import qos_profile
        w = BagWriter(path, dict(T.BAG_TOPICS), expected=[t for t in T.BAG_TOPICS if t != T.RUN_STATUS], **writer)
        for t in T.BAG_TOPICS:
            w.add_topic(t, T.BAG_TOPICS[t], [qos_profile(**T.contract_qos(t))])
        for topic, ns, raw in run_messages(duration, dt):
            w.write(topic, ns, raw)
            count += 1
        w.close()
        return count
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    plugin = {'mcap-rosbags': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, typ, typestore=ts) for t, typ in T.BAG_TOPICS.items()}
        for topic, ns, raw in sorted(run_messages(duration, dt), key=lambda m: m[1]):
            w.write(conns[topic], ns, raw)
            count += 1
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
    kinds = {'mcap': ('mcap', {}), 'mcap-zstd': ('mcap', {'compression': 'zstd'}), 'sqlite3': ('sqlite3', {}),
             'mcap-rosbags': ('mcap-rosbags', {})}
    for storage, (kind, opts) in kinds.items():
        bag = base / f'bench_{storage}'
        if bag.exists():
            import shutil
            shutil.rmtree(bag)
        t0 = time.perf_counter()
        n = write_run_bag(bag, args.duration, storage=kind, **opts)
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
        print(f'{storage:12s} {args.duration:g} s bag: {m["steps"]} steps, {n} messages ({t_write:.1f} s to write); '
              f'analyze in-process {best:.3f} s, command {t_cli:.3f} s (incl. interpreter start)')
    worst = max(v[0] for v in results.values())
    print(f'worst in-process: {worst:.3f} s ({"within" if worst < 1.0 else "OVER"} the 1 s budget)')
    if tmp:
        tmp.cleanup()
    return 0 if worst < 1.0 else 1


if __name__ == '__main__':
    sys.exit(main())

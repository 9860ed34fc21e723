#!/usr/bin/env python3
"""CPU per message of the recorder's MCAP writer against the official ``mcap`` writer.

    source scripts/env.sh && python tools/benchmark_mcap_writer.py [--steps 3000] [--repeat 7]

Writes what a 30 s lockstep run gives the recorder: 8 topics, one message each per 10 ms step
(about 100 bytes, the size of a PoseStamped), a chunk every 20 steps, into memory, through both
writers with the same calls. Prints the thread CPU time per message, the least of ``--repeat``
runs of each (thread time, so another process on the machine changes it little), their ratio,
and whether both files are the same bytes.
"""
from __future__ import annotations

import argparse
import io
import os
import time

from mcap.writer import CompressionType, Writer

from quad_psmc.io.mcap_writer import McapWriter

TOPICS = 8


def _write(writer, steps: int, data: bytes) -> float:
    writer.start(profile='ros2', library='benchmark')
    sid = writer.register_schema('geometry_msgs/msg/PoseStamped', 'ros2msg', b'std_msgs/Header header\n')
    for i in range(TOPICS):
        writer.register_channel(f'/topic{i}', 'cdr', sid, {})
    t0 = time.thread_time()
    for k in range(steps):
        ns = k * 10_000_000
        for cid in range(1, TOPICS + 1):
            writer.add_message(cid, ns, data, ns)
        if k % 20 == 19:
            writer.flush()
    writer.finish()
    return (time.thread_time() - t0) / (steps * TOPICS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=3000)
    ap.add_argument('--repeat', type=int, default=7)
    args = ap.parse_args()
    data = os.urandom(100)
    official, ours, same = [], [], True
    for _ in range(args.repeat):
        a, b = io.BytesIO(), io.BytesIO()
        official.append(_write(Writer(a, chunk_size=1 << 62, compression=CompressionType.NONE, enable_crcs=True,
                                      enable_data_crcs=True), args.steps, data))
        ours.append(_write(McapWriter(b), args.steps, data))
        same = same and a.getvalue() == b.getvalue()
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    print(f'# tools/benchmark_mcap_writer.py, {time.strftime("%Y-%m-%d %H:%M")}, load average {load} on '
          f'{os.cpu_count()} cores')
    print(f'{args.steps} steps x {TOPICS} topics, 100-byte messages, a chunk every 20 steps; least of {args.repeat}:')
    print(f'  official mcap writer: {min(official) * 1e6:.2f} us CPU per message')
    print(f'  quad_psmc McapWriter: {min(ours) * 1e6:.2f} us CPU per message '
          f'({min(official) / min(ours):.1f}x less)')
    print(f'  per 10 ms step ({TOPICS} messages): {(min(official) - min(ours)) * TOPICS * 1e6:.0f} us less')
    print(f'  the same file bytes: {"yes" if same else "NO"}')


if __name__ == '__main__':
    main()

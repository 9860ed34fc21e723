"""``python -m quad_psmc.cli.report build|derive-scenario|watch``: the paper study's report."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_psmc.analysis.report import build, watch, write_derived_scenario
from quad_psmc.io.scenario import load_scenario


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='report', description=__doc__.split('\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    b = sub.add_parser('build', help='analyse the runs of RUNS/index.tsv and write OUT/REPORT.md and figures')
    b.add_argument('runs')
    b.add_argument('--out', required=True)
    b.add_argument('--quick', action='store_true')
    d = sub.add_parser('derive-scenario', help='write a scenario copy (shortened and/or with DSMC saturation)')
    d.add_argument('scenario')
    d.add_argument('--out', required=True)
    d.add_argument('--quick', action='store_true')
    d.add_argument('--saturate', action='store_true')
    w = sub.add_parser('watch', help='print the progress of a run being recorded until PID exits')
    w.add_argument('bag')
    w.add_argument('--total', type=float, required=True)
    w.add_argument('--pid', type=int, required=True)
    w.add_argument('--label', default='')
    args = ap.parse_args(argv)
    try:
        if args.cmd == 'build':
            f = build(Path(args.runs), Path(args.out), quick=args.quick)
            print(f'report: {f}')
        elif args.cmd == 'derive-scenario':
            f = write_derived_scenario(args.scenario, Path(args.out), args.quick, args.saturate)
            print(f"{f}\t{load_scenario(str(f))['duration']:g}")
        else:
            return watch(Path(args.bag), args.total, args.pid, args.label)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 - one line
        print(f'report: error: {type(exc).__name__}: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""``ros2 run quad_psmc analyze BAG...``: metrics, tables and figures of any bags."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_psmc.analysis.analyze import csv_text, json_text, load_run, markdown_table, parse_window
from quad_psmc.io.bag_reader import BagError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='analyze', description='SPEC 7 metrics and figures of quad_psmc bags')
    ap.add_argument('bags', nargs='+', metavar='BAG', help='bag directories (or .mcap/.db3 files, or run folders)')
    ap.add_argument('--json', metavar='FILE', help='write the metrics as JSON (one object, or a list for several bags)')
    ap.add_argument('--csv', metavar='FILE', help='write the comparison table as CSV (every metric a column)')
    ap.add_argument('--window', type=parse_window, metavar='T0:T1',
                    help='restrict metrics (and plots) to a time window (s)')
    ap.add_argument('--plot', metavar='DIR', help='write PNG figures of all bags, overlaid, into DIR')
    ap.add_argument('--quiet', action='store_true', help='no table on stdout')
    args = ap.parse_args(argv)
    runs, failed = [], 0
    for bag in args.bags:
        try:
            runs.append(load_run(bag, args.window))
        except BagError as exc:
            print(f'analyze: error: {exc}', file=sys.stderr)
            failed += 1
        except Exception as exc:  # noqa: BLE001 - one line, never a traceback
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
            print(f'analyze: error: {bag}: cannot analyse ({type(exc).__name__}: {text})', file=sys.stderr)
            failed += 1
    rows = [r.metrics for r in runs]
    try:
        if rows and args.json:
            Path(args.json).write_text(json_text(rows))
        if rows and args.csv:
            Path(args.csv).write_text(csv_text(rows))
        if runs and args.plot:
            from quad_psmc.analysis.plots import plot_runs
            files = plot_runs(runs, Path(args.plot), window=args.window)
            if not args.quiet:
                print(f"figures: {', '.join(str(f) for f in files)}", file=sys.stderr)
    except OSError as exc:
        print(f'analyze: error: cannot write output: {exc}', file=sys.stderr)
        return 1
    if rows and not args.quiet:
        print(markdown_table(rows))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

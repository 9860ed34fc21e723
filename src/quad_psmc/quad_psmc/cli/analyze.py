"""``ros2 run quad_psmc analyze BAG... [--salvage]``: metrics, tables and figures of any bags (every
CRC checked; a damaged bag is one line and exit 1, or with --salvage its intact part, with a warning)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from quad_psmc.analysis.analyze import csv_text, json_text, load_run, markdown_table, parse_window
from quad_psmc.analysis.evaluation import evaluate, sentences
from quad_psmc.analysis.tables import compact_table, wide_table
from quad_psmc.io.bag_reader import BagError

FORMATS = ('text', 'md', 'csv', 'json')
EPILOG = """\
Default output: an aligned table per scenario and gain set with the key columns (controller,
PRMSE, ARMSE, max error overall and inside each disturbance window, CEE per input, p99 compute
time, steps with a commanded input beyond eq. 28), three significant digits, fitted to --width
columns. --wide: every column. --format md|csv|json: Markdown (the compact columns, or all with
--wide), CSV or JSON (every metric) on stdout.

--plot DIR writes tracking.png, inputs.png, path3d.png, error.png and wind.png (all bags
overlaid, disturbance windows shaded) and overview-RUN.png per bag (3-D path, error against
time, inputs against the eq. 28 bounds).
"""


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='analyze',
                                 description="The paper's metrics (eqs. 29-31, docs/model.md §7) and figures of bags",
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('bags', nargs='+', metavar='BAG', help='bag directories (or .mcap/.db3 files, or run folders)')
    ap.add_argument('--format', choices=FORMATS, default='text',
                    help=f"what goes to stdout: {', '.join(FORMATS)} (default: text, the compact table)")
    ap.add_argument('--wide', action='store_true', help='every column instead of the key ones (text and md)')
    ap.add_argument('--width', type=int, default=100, metavar='N',
                    help='the compact table leaves out its least important columns to fit N columns (100)')
    ap.add_argument('--json', metavar='FILE', help='write the metrics as JSON (one object, or a list for several bags)')
    ap.add_argument('--csv', metavar='FILE', help='write the comparison table as CSV (every metric a column)')
    ap.add_argument('--window', type=parse_window, metavar='T0:T1',
                    help='restrict metrics (and plots) to a time window (s)')
    ap.add_argument('--plot', metavar='DIR', help='write PNG figures of all bags, overlaid, and one overview per bag')
    ap.add_argument('--claims', action='store_true',
                    help="after the table, one sentence per claim of the paper that these runs decide")
    ap.add_argument('--no-table', action='store_true', help='no table (figures and claims only)')
    ap.add_argument('--salvage', action='store_true',
                    help='analyse the intact part of a damaged or truncated bag (with a warning)')
    ap.add_argument('--quiet', action='store_true', help='nothing on stdout')
    return ap.parse_args(argv)


def table(rows, args) -> str:
    if args.format == 'csv':
        return csv_text(rows).rstrip('\n')
    if args.format == 'json':
        return json_text(rows).rstrip('\n')
    if args.format == 'md' and args.wide:
        return markdown_table(rows)
    if args.wide:
        return wide_table(rows)
    return compact_table(rows, args.width, markdown=args.format == 'md')


def claims_text(rows, width: int) -> str:
    gains = list(dict.fromkeys(r.get('gain_set') for r in rows if r.get('gain_set')))
    lines = []
    for g in gains:
        said = sentences(evaluate(rows, g, n_boot=2000), width)
        head = f"The paper's claims that these runs decide (gains {g}; analysis.claims, decided on these bags):"
        lines += [head] + (said or ['- none: they need the runs of `ros2 run quad_psmc study`.']) + ['']
    return '\n'.join(lines).rstrip('\n') if lines else 'The paper\'s claims: no run has a gain set, none decided.'


def load(bags, window, salvage=False):
    runs, failed = [], 0
    for bag in bags:
        try:
            runs.append(load_run(bag, window, salvage=salvage))
            for w in runs[-1].data.warnings:
                print(f'analyze: warning: {w}', file=sys.stderr)
        except BagError as exc:
            print(f'analyze: error: {exc}', file=sys.stderr)
            failed += 1
        except Exception as exc:  # noqa: BLE001 - one line, never a traceback
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
            print(f'analyze: error: {bag}: cannot analyse ({type(exc).__name__}: {text})', file=sys.stderr)
            failed += 1
    return runs, failed


def main(argv=None) -> int:
    args = parse_args(argv)
    runs, failed = load(args.bags, args.window, args.salvage)
    rows = [r.metrics for r in runs]
    files = []
    try:
        if rows and args.json:
            Path(args.json).write_text(json_text(rows))
        if rows and args.csv:
            Path(args.csv).write_text(csv_text(rows))
        if runs and args.plot:
            from quad_psmc.analysis.plots import plot_overviews, plot_runs  # matplotlib only when plotting
            files = plot_runs(runs, Path(args.plot), window=args.window)
            files += plot_overviews(runs, Path(args.plot), window=args.window)
    except OSError as exc:
        print(f'analyze: error: cannot write output: {exc}', file=sys.stderr)
        return 1
    if rows and not args.quiet:
        human = args.format in ('text', 'md')
        blocks = [] if args.no_table else [table(rows, args)]
        if files:
            figs = 'Figures:\n' + '\n'.join(f'  {f}' for f in files)
            if human:
                blocks.append(figs)
            else:
                print(figs, file=sys.stderr)
        if args.claims:
            blocks.append(claims_text(rows, args.width))
        try:
            print('\n\n'.join(blocks), flush=True)
        except BrokenPipeError:   # `analyze ... | head`: the reader has what it wanted
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # no second error at exit
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

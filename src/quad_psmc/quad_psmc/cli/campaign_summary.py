"""``ros2 run quad_psmc campaign-summary DIR`` (or ``python -m quad_psmc.cli.campaign_summary``):
statistics and figures of a campaign's ``DIR/runs.csv``.

Per (scenario, mode, gain set): median, mean and 95 % bootstrap confidence interval (seeded
percentile bootstrap of the median) of each key metric over the finished runs, divergence rate.
Writes DIR/summary.{csv,json,md} and DIR/figures/{prmse_box,max_error_box,cee_box}.png; prints the
Markdown table.
"""
from __future__ import annotations

import sys
from pathlib import Path

from quad_psmc.campaign.results import read_csv
from quad_psmc.campaign.summary import summarize, summary_csv, summary_json, summary_markdown
from quad_psmc.cli.args import OneLineParser

PROG = 'campaign-summary'


def main(argv=None) -> int:
    ap = OneLineParser(prog=PROG, description='statistics and figures of a campaign (DIR/runs.csv)')
    ap.add_argument('dir', metavar='DIR', help='the campaign folder (campaign --out)')
    ap.add_argument('--out', metavar='DIR', help='where to write summary.* and figures/ (default: DIR)')
    ap.add_argument('--n-boot', type=int, default=10000, help='bootstrap resamples (default: 10000)')
    ap.add_argument('--seed', type=int, default=0, help='bootstrap seed (default: 0)')
    ap.add_argument('--no-figures', action='store_true', help='tables only')
    args = ap.parse_args(argv)
    src = Path(args.dir)
    csv_path = src / 'runs.csv' if src.is_dir() else src
    if not csv_path.is_file():
        print(f'{PROG}: error: {csv_path}: no runs.csv (not a campaign folder?)', file=sys.stderr)
        return 2
    if args.n_boot < 1:
        print(f'{PROG}: error: --n-boot must be at least 1', file=sys.stderr)
        return 2
    rows = read_csv(csv_path)
    if not rows:
        print(f'{PROG}: error: {csv_path}: no runs recorded', file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else csv_path.parent
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(rows, n_boot=args.n_boot, seed=args.seed)
    md = summary_markdown(summary)
    (out / 'summary.csv').write_text(summary_csv(summary))
    (out / 'summary.json').write_text(summary_json(summary))
    (out / 'summary.md').write_text(md)
    files = []
    if not args.no_figures:
        from quad_psmc.campaign.figures import plot_all  # matplotlib only when plotting
        files = plot_all(rows, out / 'figures')
    sys.stdout.write(md)
    print(f"{PROG}: {len(rows)} runs in {len(summary)} groups -> {out / 'summary.md'}"
          + (f", {', '.join(str(f) for f in files)}" if files else ''), file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

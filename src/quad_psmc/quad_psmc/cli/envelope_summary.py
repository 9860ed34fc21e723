"""``ros2 run quad_psmc envelope-summary DIR`` (or ``python -m quad_psmc.cli.envelope_summary``):
the figures and the report section "Where each controller fails" of an envelope, from
``DIR/envelope.csv`` and ``DIR/envelope.json``.

Writes DIR/envelope.md (the section), DIR/envelope_summary.json (every boundary, its interval and
the verdicts) and DIR/figures/{survival_<axis>,slice_<a>_<b>,sobol}.png; prints the section.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from quad_psmc.cli.args import OneLineParser, summary
from quad_psmc.envelope.report import report_lines
from quad_psmc.envelope.runner import META_NAME
from quad_psmc.envelope.summary import boundaries, load, probe_stats, verdicts
from quad_psmc.envelope.table import CSV_NAME

PROG = 'envelope-summary'


def _num(x):
    return x if x is None or math.isfinite(x) else ('inf' if x > 0 else '-inf')


def summary_json(folder: Path) -> str:
    cfg, rows = load(folder)
    bounds = boundaries(cfg, probe_stats(cfg, rows))
    out = {'failure': cfg.failure.as_dict(), 'boundaries': [
        {'axis': b.axis, 'direction': b.direction, 'mode': b.mode, 'nominal': b.nominal, 'end': b.end,
         'estimate': _num(b.estimate), 'low': _num(b.interval[0]), 'high': _num(b.interval[1]),
         'probes': [{'value': v, 'survived': k, 'n': n} for v, k, n in b.points]} for b in bounds],
        'verdicts': [dict(axis=a, direction=d, **v) for (a, d), v in verdicts(bounds).items()]}
    return json.dumps(out, indent=1) + '\n'


def main(argv=None) -> int:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('dir', metavar='DIR', help='the envelope folder (envelope --out)')
    ap.add_argument('--no-figures', action='store_true', help='tables only')
    args = ap.parse_args(argv)
    folder = Path(args.dir)
    for name in (META_NAME, CSV_NAME):
        if not (folder / name).is_file():
            print(f'{PROG}: error: {folder / name}: missing (not an envelope folder?)', file=sys.stderr)
            return 2
    try:
        cfg, rows = load(folder)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f'{PROG}: error: {folder}: unreadable envelope ({type(exc).__name__}: {exc})', file=sys.stderr)
        return 2
    if not rows:
        print(f'{PROG}: error: {folder / CSV_NAME}: no runs recorded', file=sys.stderr)
        return 2
    files = []
    if not args.no_figures:
        from quad_psmc.envelope.figures import plot_all  # matplotlib only when plotting
        files = plot_all(cfg, rows, folder / 'figures')
    lines = report_lines(folder, [str(f.relative_to(folder)) for f in files])
    text = '\n'.join(lines).rstrip('\n') + '\n'
    (folder / 'envelope.md').write_text(text)
    (folder / 'envelope_summary.json').write_text(summary_json(folder))
    sys.stdout.write(text)
    print(f"{PROG}: {len(rows)} runs -> {folder / 'envelope.md'}" + (f', {len(files)} figures' if files else ''),
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

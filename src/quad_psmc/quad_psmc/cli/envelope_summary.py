"""``ros2 run quad_psmc envelope-summary DIR`` (or ``python -m quad_psmc.cli.envelope_summary``):
the figures and the report section "Where each controller fails" of an envelope, from
``DIR/envelope.csv`` and ``DIR/envelope.json``.

Writes envelope.md (the section), envelope_summary.json (every boundary, its interval and the
verdicts) and figures/{survival_<axis>,slice_<a>_<b>,sobol}.png into DIR, or into ``--out DIR2``
(which then also gets copies of envelope.csv and envelope.json); prints the section.
"""
from __future__ import annotations

import sys
from pathlib import Path

from quad_psmc.cli.args import OneLineParser, summary
from quad_psmc.envelope.report import write_summary
from quad_psmc.envelope.runner import META_NAME
from quad_psmc.envelope.summary import load
from quad_psmc.envelope.table import CSV_NAME

PROG = 'envelope-summary'


def check_folder(folder: Path) -> str | None:
    """Why ``folder`` cannot be summarised (one line), or None."""
    for name in (META_NAME, CSV_NAME):
        if not (folder / name).is_file():
            return f'{folder / name}: missing (not an envelope folder?)'
    try:
        _, rows = load(folder)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f'{folder}: unreadable envelope ({type(exc).__name__}: {exc})'
    return None if rows else f'{folder / CSV_NAME}: no runs recorded'


def main(argv=None) -> int:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('dir', metavar='DIR', help='the envelope folder (envelope --out)')
    ap.add_argument('--out', metavar='DIR2', help='where to write the section, the figures and copies of the '
                    'CSV and the configuration (default: DIR)')
    ap.add_argument('--no-figures', action='store_true', help='tables only')
    args = ap.parse_args(argv)
    folder = Path(args.dir)
    why = check_folder(folder)
    if why:
        print(f'{PROG}: error: {why}', file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else folder
    text, files = write_summary(folder, out, figures=not args.no_figures)
    sys.stdout.write(text)
    print(f"{PROG}: -> {out / 'envelope.md'}" + (f', {len(files)} figures in {out / "figures"}' if files else ''),
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

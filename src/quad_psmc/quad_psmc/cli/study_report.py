"""``ros2 run quad_psmc study-report`` (or ``python -m quad_psmc.cli.study_report``): the report
over seeds (issue 13) from campaign folders.

    study-report --campaign campaigns/eval [more folders] [--tuning config/controllers/tuning]
                 [--old docs/report/REPORT-one-seed.md] [--out docs/report/REPORT.md] [--note TEXT ...]
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from quad_psmc.analysis.study import build, load_runs
from quad_psmc.cli.args import OneLineParser, summary
from quad_psmc.tuning.objective import P_DIVERGED
from quad_psmc.tuning.output import convergence_figure, load_records, mode_figure

PROG = 'study-report'


def parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('--campaign', nargs='+', required=True, help='campaign folders (runs/*/metrics.json)')
    ap.add_argument('--tuning', default='config/controllers/tuning', help='tuning records (MODE.json)')
    ap.add_argument('--trials', help='folder of MODE-trials.json (the tuner\'s trials.json) for the divergence table')
    ap.add_argument('--old', help='the one-seed REPORT.md to list changed verdicts against')
    ap.add_argument('--out', default='docs/report/REPORT.md')
    ap.add_argument('--note', action='append', default=[], help='a line for the report\'s header (repeatable)')
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    runs = load_runs(args.campaign)
    if not runs:
        print(f'{PROG}: error: no runs in {", ".join(args.campaign)}', file=sys.stderr)
        return 2
    out = Path(args.out)
    figs = out.parent / 'figures'
    figs.mkdir(parents=True, exist_ok=True)
    records = load_records(args.tuning) if Path(args.tuning).is_dir() else {}
    fig_rel = None
    if records:
        convergence_figure(records, figs / 'tuning-convergence.png')
        for m, r in records.items():
            mode_figure(r, figs / f'tuning-{m}.png')
        fig_rel = 'figures/tuning-convergence.png'
    old = Path(args.old).read_text() if args.old else None
    trials = {}
    if args.trials and Path(args.trials).is_dir():
        for f in sorted(Path(args.trials).glob('*-trials.json')):
            trials[f.name[:-len('-trials.json')]] = json.loads(f.read_text())
    text, table = build(runs, records, old, fig_rel, args.note, trials, P_DIVERGED)
    out.write_text(text)
    (out.parent / 'verdicts.json').write_text(json.dumps(
        {g: [v.__dict__ for v in vs] for g, vs in table.items()}, indent=1, default=str) + '\n')
    for d in args.campaign:
        shutil.copy(Path(d) / 'runs.csv', out.parent / f'runs-{Path(d).name}.csv') if (Path(d) / 'runs.csv').is_file() \
            else None
    print(f'{PROG}: {len(runs)} runs -> {out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""``ros2 run quad_psmc tune MODE`` (or ``python -m quad_psmc.cli.tune``): tune MODE's gains with
Optuna (seeded TPE) on the training set, through the campaign engine's Dask workers.

    tune psmc --trials 16 [--seed 0] [--batch 4] [--workers N] [--out tuning/psmc] [--write]

Writes OUT/trials.json, OUT/record.json, OUT/convergence.png and OUT/batches/ (one campaign per
batch). --write also stores the record in config/controllers/tuning/MODE.json and regenerates
config/controllers/tuned.yaml from every record (docs/tuning.md). Exit 2 for bad arguments.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from quad_psmc.campaign.engine import ROOT
from quad_psmc.campaign.results import atomic_write, code_revision
from quad_psmc.campaign.spec import CampaignError
from quad_psmc.cli.args import OneLineParser, add_cluster_options, cluster_options, summary
from quad_psmc.controllers import MODES
from quad_psmc.tuning.output import convergence_figure, load_records, mode_figure, record, render
from quad_psmc.tuning.study import DEFAULT_BATCH, TuneConfig, check_space, tune
from quad_psmc.tuning.training import quick_training

PROG = 'tune'
SOURCE_CONFIG = ROOT / 'config' / 'controllers'


def parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('mode', choices=list(MODES))
    ap.add_argument('--trials', type=int, default=16, help='trial budget (the same for every mode; default 16)')
    ap.add_argument('--seed', type=int, default=0, help='TPE sampler seed (default 0)')
    ap.add_argument('--batch', type=int, default=DEFAULT_BATCH, help='trials asked per batch (default 4)')
    ap.add_argument('--workers', type=int, help='local Dask worker processes (default: one per core)')
    ap.add_argument('--out', help='output folder (default: tuning/MODE)')
    ap.add_argument('--write', action='store_true',
                    help='store the record and regenerate config/controllers/tuned.yaml')
    ap.add_argument('--config', default=str(SOURCE_CONFIG), help='the config/controllers folder --write updates')
    ap.add_argument('--quick', type=float, metavar='SECONDS', help='tests: two scenarios of SECONDS each')
    add_cluster_options(ap)
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.trials < 1 or args.batch < 1:
        print(f'{PROG}: error: --trials and --batch must be at least 1', file=sys.stderr)
        return 2
    bad = check_space(args.mode)
    if bad:
        print(f'{PROG}: error: search space of {args.mode}: ' + '; '.join(bad), file=sys.stderr)
        return 2
    try:
        cluster = cluster_options(args)
    except CampaignError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    cfg = TuneConfig(args.mode, args.trials, args.seed, args.batch, workers=args.workers, **cluster)
    if args.quick:
        cfg.training = quick_training(args.quick)
    out = Path(args.out or f'tuning/{args.mode}')
    if (out / 'batches').exists():
        print(f'{PROG}: error: {out} already holds a tuning run; use another --out', file=sys.stderr)
        return 2
    try:
        res = tune(cfg, out, log=lambda s: print(s, file=sys.stderr))
    except CampaignError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    rec = record(cfg, res, code_revision(ROOT))
    atomic_write(out / 'record.json', json.dumps(rec, indent=1) + '\n')
    mode_figure(rec, out / 'convergence.png')
    if args.write:
        cdir = Path(args.config)
        (cdir / 'tuning').mkdir(exist_ok=True)
        atomic_write(cdir / 'tuning' / f'{args.mode}.json', json.dumps(rec, indent=1) + '\n')
        records = load_records(cdir / 'tuning')
        atomic_write(cdir / 'tuned.yaml', render(records))
        convergence_figure(records, out / 'convergence-all.png')
    print(f'{PROG}: {args.mode}: best objective {res.best_value:.4g} (trial {res.best_trial} of {args.trials}) '
          f'in {res.wall_s:.0f} s -> {out}'
          + (f'; {Path(args.config) / "tuned.yaml"} regenerated' if args.write else ''),
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

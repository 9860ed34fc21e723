"""``ros2 run quad_psmc tune MODE`` (or ``python -m quad_psmc.cli.tune``): tune MODE's gains with
Optuna (seeded TPE) on the training set, through the campaign engine's Dask workers, in a study
stored in SQLite that a later call with the same arguments resumes (after Ctrl-C or kill -9).

    tune psmc --trials 16 [--seed 0] [--batch 4] [--workers N] [--config DIR] [--out DIR]
    tune dsmc --trials 200 --seed 3          # resumes dsmc-s3 until it holds 200 trials
    tune --refresh                           # records, gain sets and figures from the storage only
    tune dsmc --validate                     # every seed's best set on the validation set; chooses `tuned`
    tune dsmc --leave-out case1_figure8 --trials 200; tune dsmc --validate-loo

The study lives in CONFIG/tuning/NAME.sqlite3 (NAME = MODE[-loo-SCENARIO][-wW]-sSEED; CONFIG is
config/controllers); after each call its record CONFIG/tuning/NAME.json and the gain sets
CONFIG/tuned.yaml and CONFIG/tuned-s0.yaml ... are generated from every stored study
(docs/tuning.md); OUT (default tuning/NAME) holds the batch campaigns. Exit 2 for bad arguments,
130 when interrupted (the record is written; the next call resumes).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from quad_psmc.campaign.engine import ROOT, Options
from quad_psmc.campaign.results import atomic_write, code_revision
from quad_psmc.campaign.spec import CampaignError
from quad_psmc.cli.args import OneLineParser, add_cluster_options, cluster_options, summary
from quad_psmc.controllers import MODES
from quad_psmc.io.config import TUNING_SEEDS
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.output import (convergence_figure, gain_set_texts, is_main, load_validation, mode_figure,
                                     records_from_storage, render, tuned_choice, versions)
from quad_psmc.tuning.tables import tables_markdown
from quad_psmc.tuning.study import DEFAULT_BATCH, TuneConfig, check_space, tune
from quad_psmc.tuning.training import SCENARIOS, VALIDATION_SEEDS, leave_out, quick_training
from quad_psmc.tuning.validate import leave_one_out, validate

PROG = 'tune'
SOURCE_CONFIG = ROOT / 'config' / 'controllers'


def parser() -> OneLineParser:
    """The command line of ``tune``."""
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('mode', nargs='?', choices=list(MODES))
    ap.add_argument('--trials', type=int, default=16, help='the study\'s trial budget (default 16); '
                    'a stored study is resumed until it holds this many')
    ap.add_argument('--seed', type=int, default=0, help=f'TPE sampler seed (default 0; the study uses '
                    f'{TUNING_SEEDS[0]}-{TUNING_SEEDS[-1]})')
    ap.add_argument('--batch', type=int, default=DEFAULT_BATCH, help='trials asked per batch (default 4)')
    ap.add_argument('--workers', type=int, help='local Dask worker processes (default: one per core)')
    ap.add_argument('--leave-out', choices=list(SCENARIOS), help='train without this scenario (leave-one-out)')
    ap.add_argument('--effort-weight', type=float, default=O.W_EFFORT,
                    help=f'cm per %% of effort (default {O.W_EFFORT:g}; the sensitivity study uses '
                         f'{", ".join(f"{w:g}" for w in O.EFFORT_WEIGHTS)})')
    ap.add_argument('--out', help='batch campaigns (default: tuning/NAME)')
    ap.add_argument('--config', default=str(SOURCE_CONFIG),
                    help='the config/controllers folder: storage and records in its tuning/, gain sets in it')
    ap.add_argument('--figures', help='write convergence figures (one per mode) into this folder')
    ap.add_argument('--refresh', action='store_true', help='fly nothing: regenerate records and gain sets')
    ap.add_argument('--validate', action='store_true',
                    help='fly every seed\'s best set of MODE on the validation set (full length) and choose `tuned`')
    ap.add_argument('--validate-loo', action='store_true',
                    help='fly each leave-one-out study\'s best set of MODE on the scenario it left out')
    ap.add_argument('--quick', type=float, metavar='SECONDS', help='tests: two scenarios of SECONDS each')
    add_cluster_options(ap)
    return ap


def regenerate(cdir: Path, figures: Path | None = None) -> dict:
    """Every record from the storage in CDIR/tuning, then the gain sets and (optionally) the figures."""
    records = records_from_storage(cdir / 'tuning')
    for name, r in records.items():
        atomic_write(cdir / 'tuning' / f'{name}.json', json.dumps(r, indent=1) + '\n')
    for fname, text in gain_set_texts(cdir / 'tuning').items():
        atomic_write(cdir / fname, text)
    # the other studies' best sets (leave-one-out, effort weights): files a campaign takes as gain sets
    for name, r in records.items():
        if not is_main(r) and r['trials']:
            (cdir / 'tuning' / 'sets').mkdir(exist_ok=True)
            atomic_write(cdir / 'tuning' / 'sets' / f'{name}.yaml',
                         render({r['mode']: (r, None)}, name, r.get('w_effort', O.W_EFFORT)))
    tdir = cdir / 'tuning'
    atomic_write(tdir / 'TABLES.md', tables_markdown({n: r for n, r in records.items() if r['trials']},
                                                     load_validation(tdir), tuned_choice(tdir)))
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        main = {n: r for n, r in records.items() if is_main(r) and r['trials']}
        for mode in MODES:
            mine = [r for r in main.values() if r['mode'] == mode]
            if mine:
                mode_figure(mine, figures / f'tuning-{mode}.png')
        if main:
            convergence_figure(main, figures / 'tuning-convergence.png')
    return records


def _code_revision() -> str:
    """The code's revision, ``+dirty`` only for uncommitted changes outside the tuner's own output
    (the stored studies and the gain sets they generate change while a study runs)."""
    rev = code_revision(ROOT)
    try:
        dirty = subprocess.run(['git', '-C', str(ROOT), 'status', '--porcelain', '--untracked-files=no', '--', '.',
                                ':!config/controllers/tuning', ':!config/controllers/tuned*.yaml'],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return rev
    return rev.removesuffix('+dirty') + ('+dirty' if dirty else '')


def _session() -> dict:
    load = os.getloadavg() if hasattr(os, 'getloadavg') else (float('nan'),) * 3
    return {'code_revision': _code_revision(), 'versions': versions(), 'cpus': os.cpu_count(),
            'load_avg_at_start': [round(v, 2) for v in load]}


def _config(args) -> TuneConfig | str:
    if args.trials < 1 or args.batch < 1:
        return '--trials and --batch must be at least 1'
    if not args.effort_weight >= 0:
        return '--effort-weight must be >= 0'
    bad = check_space(args.mode)
    if bad:
        return f'search space of {args.mode}: ' + '; '.join(bad)
    try:
        cluster = cluster_options(args)
    except CampaignError as exc:
        return str(exc)
    cfg = TuneConfig(args.mode, args.trials, args.seed, args.batch, workers=args.workers, w_effort=args.effort_weight,
                     **cluster)
    if args.quick:
        cfg.training = quick_training(args.quick)
    if args.leave_out:
        cfg.training, cfg.leave_out = leave_out(args.leave_out, cfg.training), args.leave_out
    return cfg


def _validate(args, cdir: Path, figures: Path | None) -> int:
    """``--validate`` / ``--validate-loo``: a resumable campaign, its record in CDIR/tuning/validation/."""
    name = f'{args.mode}-loo' if args.validate_loo else args.mode
    out = Path(args.out or f'tuning/validation-{name}')
    try:
        opts = Options(workers=args.workers, **cluster_options(args))
        regenerate(cdir)
        if args.validate_loo:
            rec = leave_one_out(args.mode, cdir / 'tuning', out, opts, window_s=args.quick)
        else:
            quick = quick_training(args.quick, VALIDATION_SEEDS) if args.quick else None
            rec = validate(args.mode, cdir / 'tuning', out, opts, vset=quick)
    except CampaignError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: {name}: interrupted (the next call resumes {out})', file=sys.stderr)
        return 130
    rec.update(_session())
    (cdir / 'tuning' / 'validation').mkdir(parents=True, exist_ok=True)
    atomic_write(cdir / 'tuning' / 'validation' / f'{name}.json', json.dumps(rec, indent=1) + '\n')
    regenerate(cdir, figures)
    print(f'{PROG}: {name}: validated in {rec["wall_s"]:.0f} s -> {cdir / "tuning" / "validation" / (name + ".json")}',
          file=sys.stderr)
    return 0


def main(argv=None) -> int:
    """Run, resume, validate or refresh a study; the exit status."""
    args = parser().parse_args(argv)
    cdir = Path(args.config)
    figures = Path(args.figures) if args.figures else None
    if args.refresh:
        records = regenerate(cdir, figures)
        print(f'{PROG}: {len(records)} stored studies -> records and gain sets in {cdir}', file=sys.stderr)
        return 0
    if args.mode is None:
        print(f'{PROG}: error: a MODE is needed (or --refresh)', file=sys.stderr)
        return 2
    if args.validate or args.validate_loo:
        return _validate(args, cdir, figures)
    try:
        cfg = _config(args)
        if isinstance(cfg, str):
            raise CampaignError(cfg)
        out = Path(args.out or f'tuning/{cfg.name}')
        res = tune(cfg, cdir / 'tuning' / f'{cfg.name}.sqlite3', out, log=lambda s: print(s, file=sys.stderr),
                   session=_session())
    except (CampaignError, ValueError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    records = regenerate(cdir, figures)
    atomic_write(out / 'record.json', json.dumps(records[cfg.name], indent=1) + '\n')
    state = 'interrupted (the next call resumes)' if res.interrupted else 'done'
    print(f'{PROG}: {cfg.name}: {state}: {records[cfg.name]["trials"]} of {cfg.trials} trials, best objective '
          f'{res.best_value:.4g} (trial {res.best_trial}), {res.wall_s:.0f} s this call; '
          f'{cdir / "tuning" / (cfg.name + ".json")} and the gain sets regenerated', file=sys.stderr)
    return 130 if res.interrupted else 0


if __name__ == '__main__':
    sys.exit(main())

"""``ros2 run quad_psmc campaign`` (or ``python -m quad_psmc.cli.campaign``): a Monte Carlo
campaign, every scenario x mode x gain set x seed, on Dask.

    campaign --scenarios case2_square_wind,table3_line_wind --modes dsmc,nmpc --gain-sets tuned \\
             --seeds 0-19 --out campaigns/wind [--engine inproc|graph] [--workers N] \\
             [--scheduler tls://HOST:8786 --tls-ca CA --tls-cert CERT --tls-key KEY] \\
             [--param wind.force_gain=0.1 ...] [--realism PROFILE] [--resume]

Writes DIR/runs.csv (one row per run, written as each run finishes) and DIR/runs/<run>/metrics.json
(with --engine graph also the run's bag, logs and parameters). Exit status: 0 when every run has
a result (finished or diverged), 1 when some are ``fault``, 2 for bad arguments, 130 when
interrupted (--resume continues where it stopped).
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from quad_psmc.campaign.engine import ENGINES, Campaign, Options
from quad_psmc.campaign.spec import CampaignError, build_plan, parse_names, parse_param, parse_seeds
from quad_psmc.cli.args import OneLineParser, add_cluster_options, cluster_options, summary
from quad_psmc.cli.progress import Progress
from quad_psmc.cli.registry import gain_sets, modes
from quad_psmc.io.config import ConfigError
from quad_psmc.io.realism import profile_names

PROG = 'campaign'


def parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('--scenarios', required=True, help='comma-separated scenario names or .yaml paths')
    ap.add_argument('--modes', required=True, help=f"comma-separated controller modes ({', '.join(modes())})")
    ap.add_argument('--gain-sets', default='tuned', help=f"comma-separated gain sets: {', '.join(gain_sets())} or "
                    ".yaml paths (default: tuned)")
    ap.add_argument('--seeds', default='0', help="seeds: ranges and lists, e.g. '0-19,25' (default: 0)")
    ap.add_argument('--out', required=True, help='campaign folder (runs.csv, runs/<run>/)')
    ap.add_argument('--engine', choices=ENGINES, default='inproc',
                    help='inproc: the in-process closed loop (default); graph: the full ROS 2 node graph per run')
    ap.add_argument('--workers', type=int, help='local worker processes (default: one per core; graph: at most 2); '
                    'with --scheduler: the most runs in flight for --engine graph')
    ap.add_argument('--param', action='append', default=[], metavar='KEY=VALUE',
                    help='scenario override, e.g. wind.force_gain=0.1 or duration=5 (repeatable)')
    ap.add_argument('--realism', metavar='PROFILE',
                    help=f"every run under this realism profile (docs/realism.md): {', '.join(_profiles())} or a "
                         ".yaml path (default: each scenario's own, else ideal)")
    ap.add_argument('--resume', action='store_true', help='continue the campaign in --out: recorded runs are kept')
    ap.add_argument('--every-seed', action='store_true',
                    help='fly every seed of a scenario that does not use its seed (no gusts, no drawn mass offset); '
                         'by default the in-process engine flies its lowest seed once and records the others as '
                         'copies (same_as_seed)')
    ap.add_argument('--progress-interval', type=float, default=10.0, help=argparse.SUPPRESS)
    add_cluster_options(ap)
    return ap


def _profiles() -> list[str]:
    try:
        return profile_names()
    except ConfigError:
        return []


def plan_from_args(args):
    overrides = dict(parse_param(p) for p in args.param)
    if args.realism is not None:
        overrides['realism'] = args.realism
    return build_plan(parse_names(args.scenarios, 'scenarios'), parse_names(args.modes, 'modes'),
                      parse_names(args.gain_sets, 'gain-sets'), parse_seeds(args.seeds), overrides)


class Display:
    """Campaign events -> a Progress bar / lines, plus one line per fault."""

    def __init__(self, out: Path, interval: float):
        self.out, self.interval = out, interval
        self.progress: Progress | None = None

    def __call__(self, kind, c, row=None):
        if kind == 'start':
            where = f'{c.workers} workers' if c.workers else 'nothing to run'
            print(f'{PROG}: {c.total} runs, {c.before} already recorded, {c.to_run} to run ({where}) -> {self.out}',
                  file=sys.stderr)
            self.progress = Progress(c.total, PROG, 'runs', interval=self.interval, done_at_start=c.before,
                                     failures_name='faults')
        elif kind in ('row', 'tick') and self.progress:
            note = f'{c.diverged} diverged' if c.diverged else ''
            self.progress.update(c.before + c.done, c.faults, note)
            if row is not None and row['status'] == 'fault':
                self.progress.message(f"{PROG}: fault: {row['scenario']}-{row['mode']}-{row['gain_set']}-"
                                      f"{row['seed']}: {row['reason']}")
        elif kind == 'end':
            if self.progress:
                self.progress.close()
            state = 'interrupted' if c.interrupted else 'done'
            print(f'{PROG}: {state}: {c.before + c.done}/{c.total} runs recorded ({c.finished} finished, '
                  f'{c.diverged} diverged, {c.faults} faults this session) in {c.elapsed:.1f} s -> '
                  f'{self.out / "runs.csv"}' + ('; --resume continues' if c.interrupted else ''), file=sys.stderr)


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        cluster = cluster_options(args)
        plan = plan_from_args(args)
        for note in plan.notes:
            print(f'{PROG}: note: {note}', file=sys.stderr)
        out = Path(args.out)
        opts = Options(engine=args.engine, workers=args.workers, resume=args.resume, every_seed=args.every_seed,
                       **cluster)
        signal.signal(signal.SIGTERM, _sigterm)
        counts = Campaign(plan, out, opts, Display(out, args.progress_interval)).run()
    except CampaignError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130
    if counts.interrupted:
        return 130
    return 1 if counts.faults else 0


if __name__ == '__main__':
    sys.exit(main())

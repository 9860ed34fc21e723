"""``ros2 run quad_psmc study`` (or ``python -m quad_psmc.cli.study``): the paper's study in one
command: the campaigns it needs (resumable), every claim of the paper decided on their runs, and
the report (OUT/REPORT.md, OUT/verdicts.json, OUT/figures/, OUT/runs-*.csv.gz, OUT/study.json).

    study --out docs/report [--engine inproc|graph] [--seeds 0-19] [--gain-sets tuned,hand,paper]
          [--wind-gains 0.05,0.1,0.4] [--runs campaigns/study] [--workers N]
          [--scheduler tls://HOST:PORT --tls-ca CA --tls-cert CERT --tls-key KEY]
          [--realism PROFILE [--ideal DIR]] [--report-only] [--reuse-tables] [--no-figures]

With one seed every claim rests on one run (no interval): ``--seeds 1 --engine graph`` is the
one-seed study flown in the ROS 2 graph. ``--realism realistic`` flies every run under a realism
profile (docs/realism.md; runs in campaigns/study-realistic) and adds a section with every verdict
beside the ideal study's (its runs: ``--ideal``, default the ideal study's campaign folders, else
the run tables of docs/report), each controller's chattering and its estimator's NEES.
``--report-only`` decides and writes again from what is there: the campaign folders under --runs,
or else the run tables in OUT. Exit status: 0, 1 when a campaign recorded faults, 2 for bad
arguments, 130 when interrupted (the same command resumes).
"""
from __future__ import annotations

import argparse
import shlex
import signal
import sys
from pathlib import Path

from quad_psmc.analysis.claims import SCENARIOS
from quad_psmc.campaign.engine import ENGINES
from quad_psmc.campaign.spec import CampaignError, parse_names, parse_seeds
from quad_psmc.cli.args import OneLineParser, add_cluster_options, cluster_options, summary
from quad_psmc.cli.campaign import Display
from quad_psmc.cli.registry import gain_sets, modes
from quad_psmc.io.config import ConfigError, config_dir
from quad_psmc.io.realism import profile_names, resolve_realism
from quad_psmc.study.run import StudyConfig, run
from quad_psmc.study.sections import tuning_lines

PROG = 'study'


def parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=summary(__doc__),
                       epilog=f"The study's scenarios: {', '.join(SCENARIOS)}.")
    ap.add_argument('--out', required=True, help='the report folder (REPORT.md, verdicts.json, figures/)')
    ap.add_argument('--runs', help='where the campaign folders go (default: campaigns/study, or '
                    'campaigns/study-graph for the graph engine)')
    ap.add_argument('--engine', choices=ENGINES, default='inproc', help='inproc (default) or graph')
    ap.add_argument('--seeds', default='0-19', help="evaluation seeds, e.g. '0-19' (default) or '1'")
    ap.add_argument('--gain-sets', default='tuned,hand,paper', help=f"comma-separated, of {', '.join(gain_sets())}")
    ap.add_argument('--modes', default=','.join(modes()), help=f"comma-separated, of {', '.join(modes())}")
    ap.add_argument('--wind-gains', default='0.05,0.1,0.4', help="other wind force gains (N s/m) for the wind "
                    "claims, comma-separated; '' for none")
    ap.add_argument('--workers', type=int, help='local worker processes (default: one per core)')
    ap.add_argument('--realism', metavar='PROFILE', help='every run under this realism profile '
                    f"({', '.join(_profiles())} or a .yaml path; docs/realism.md), beside the ideal study")
    ap.add_argument('--ideal', metavar='DIR', help="the ideal study's campaign folders or report (its runs-*.csv.gz) "
                    'for --realism (default: the default --runs of the ideal study, else docs/report)')
    ap.add_argument('--report-only', action='store_true', help='fly nothing; decide and write from what is there')
    ap.add_argument('--reuse-tables', action='store_true', help="before a campaign flies, its folder takes the "
                    "runs of OUT's run table it does not hold that the plan still has, finished or diverged, in "
                    'process, with the gains they have now (kept with the code revision that flew them): only the '
                    'rest is flown')
    ap.add_argument('--no-figures', action='store_true', help='no figures (they fly one seed again in process)')
    ap.add_argument('--figures', action='store_true', help='with --report-only: draw the figures too (off '
                    'by default there: drawing flies one seed again with today\'s code)')
    ap.add_argument('--tuning', help='the tuning records for the report (default: the config folder\'s '
                    'controllers/tuning)')
    ap.add_argument('--note', action='append', default=[], help="a line for the report's header (repeatable)")
    ap.add_argument('--progress-interval', type=float, default=10.0, help=argparse.SUPPRESS)
    add_cluster_options(ap)
    return ap


def _gains(text: str) -> list[float]:
    try:
        out = [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise CampaignError(f"--wind-gains '{text}': expected numbers (N s/m), e.g. 0.05,0.1") from None
    if any(not g > 0 for g in out):
        raise CampaignError(f"--wind-gains '{text}': every gain must be > 0")
    return out


def _profiles() -> list[str]:
    try:
        return profile_names()
    except ConfigError:
        return []


def _realism(args) -> tuple[str | None, list, str]:
    """(the profile's name, where the ideal study's runs are, the runs folder's suffix)."""
    if args.realism is None:
        if args.ideal is not None:
            raise CampaignError('--ideal goes with --realism')
        return None, [], ''
    name = resolve_realism(args.realism, '--realism')['name']
    ideal_runs = 'campaigns/study-graph' if args.engine == 'graph' else 'campaigns/study'
    return args.realism, [args.ideal] if args.ideal else [ideal_runs, 'docs/report'], f'-{name}'


def config_from_args(args, argv) -> StudyConfig:
    realism, ideal, suffix = _realism(args)
    runs = Path(args.runs or ('campaigns/study-graph' if args.engine == 'graph' else 'campaigns/study') + suffix)
    if args.workers is not None and args.workers < 1:
        raise CampaignError('--workers must be at least 1')
    if args.reuse_tables and args.engine == 'graph':
        raise CampaignError('--reuse-tables: in-process studies only (a run table lacks what a graph run records '
                            'beside its metrics: its run status and its bag)')
    return StudyConfig(out=Path(args.out), runs=runs, engine=args.engine, seeds=parse_seeds(args.seeds),
                       gain_sets=parse_names(args.gain_sets, 'gain-sets'), wind_gains=_gains(args.wind_gains),
                       modes=parse_names(args.modes, 'modes'), workers=args.workers, **cluster_options(args),
                       report_only=args.report_only, reuse_tables=args.reuse_tables,
                       figures=not args.no_figures and (args.figures or not args.report_only), notes=args.note,
                       command=' '.join(['study'] + [shlex.quote(a) for a in argv]), realism=realism, ideal=ideal,
                       **({'title': f'The study under the `{realism}` realism profile: every claim of the paper, '
                                    'decided on the runs'} if realism else {}))


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    try:
        cfg = config_from_args(args, argv)
        signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
        tuning = Path(args.tuning) if args.tuning else config_dir() / 'controllers' / 'tuning'
        _, faults = run(cfg, events=lambda d: Display(d, args.progress_interval), tuning=tuning_lines(tuning))
    except (CampaignError, ConfigError, FileNotFoundError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; no report written; the same command resumes', file=sys.stderr)
        return 130
    if faults:
        print(f'{PROG}: {faults} runs ended in a fault (they count as diverged; --resume flies them again)',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())

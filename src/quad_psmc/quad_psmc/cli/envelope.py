"""``ros2 run quad_psmc envelope`` (or ``python -m quad_psmc.cli.envelope``): robustness envelopes,
where each controller fails along each axis, on the campaign engine.

    envelope --modes dsmc,nmpc,psmc --gain-set tuned --scenario case2_square_wind \\
             --axis wind_force=0.2:2 [--axis ...] --seeds 0-9 --out DIR [--workers N] \\
             [--scheduler tls://HOST:8786 --tls-ca CA --tls-cert CERT --tls-key KEY] \\
             [--resume] [--realism NAME] [--depth D] \\
             [--slice AXIS,AXIS] [--sobol N] [--prmse-cap CM] [--param KEY=VALUE] \\
             [--report-dir DIR2] [--estimate]

Without --axis: the six default axes at their default ranges (docs/envelope.md). Writes
DIR/envelope.json (the configuration and the failure definition), DIR/envelope.csv (one row per
run), DIR/scenarios/<probe>.yaml and the campaign engine's DIR/runs.csv, DIR/runs/. Exit status:
0 when every run has a result, 1 when some are faults, 2 for bad arguments, 130 when interrupted
(--resume continues where it stopped, recomputing nothing recorded; --resume on an empty folder
starts it, so one command both starts and continues). At the end the report section and its
figures are written (into DIR, or --report-dir DIR2); ``envelope-summary DIR`` writes them again.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from pathlib import Path

from quad_psmc.campaign.spec import CampaignError, parse_names, parse_param, parse_seeds
from quad_psmc.cli.args import OneLineParser, add_cluster_options, cluster_options, summary
from quad_psmc.cli.progress import Progress, format_seconds
from quad_psmc.cli.registry import gain_sets, modes
from quad_psmc.envelope.axes import AXES, DEFAULT_AXES, AxisError, parse_axis, resolve_axes
from quad_psmc.envelope.design import DEFAULT_DEPTH, DEFAULT_SLICE_POINTS, EnvelopeConfig, base_scenario, \
    check_grid, check_slices
from quad_psmc.envelope.failure import DEFAULT_PRMSE_CAP_CM, FailureRule
from quad_psmc.envelope.realism import apply_realism
from quad_psmc.envelope.report import write_summary
from quad_psmc.envelope.runner import EnvOptions, Envelope, calibrate, estimate

PROG = 'envelope'
DEFAULT_MODES = 'dsmc,nmpc,psmc'


def parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=summary(__doc__))
    ap.add_argument('--modes', default=DEFAULT_MODES, help=f"comma-separated controller modes ({', '.join(modes())}; "
                    f'default: {DEFAULT_MODES})')
    ap.add_argument('--gain-set', default='tuned', help=f"gain set: {', '.join(gain_sets())} or a .yaml path "
                    '(default: tuned)')
    ap.add_argument('--scenario', default='case2_square_wind', help='the base scenario (default: case2_square_wind)')
    ap.add_argument('--axis', action='append', default=[], metavar='NAME=LO:HI',
                    help=f"an axis and its range (repeatable; NAME alone: its default range); axes: {', '.join(AXES)}; "
                    f"default: {', '.join(DEFAULT_AXES)}")
    ap.add_argument('--seeds', default='0-9', help="seeds of each probe, e.g. '0-9' (default: 0-9)")
    ap.add_argument('--out', required=True, help='envelope folder')
    ap.add_argument('--workers', type=int, help='local worker processes (default: one per core)')
    ap.add_argument('--resume', action='store_true', help='continue the envelope in --out: recorded runs are kept')
    ap.add_argument('--realism', metavar='NAME', help='a realism profile (config/realism/NAME.yaml) on every probe')
    ap.add_argument('--depth', type=int, default=DEFAULT_DEPTH,
                    help=f'bisection steps after the end probe (default: {DEFAULT_DEPTH})')
    ap.add_argument('--slice', action='append', default=[], metavar='AXIS,AXIS',
                    help='a 2-D slice over two of the axes (repeatable)')
    ap.add_argument('--slice-points', type=int, default=DEFAULT_SLICE_POINTS,
                    help=f'points per slice axis (default: {DEFAULT_SLICE_POINTS})')
    ap.add_argument('--sobol', type=int, default=0, metavar='N',
                    help='Sobol indices from N base samples (a power of two; N (axes + 2) probes of one seed)')
    ap.add_argument('--prmse-cap', type=float, default=DEFAULT_PRMSE_CAP_CM,
                    help=f'a finished run with a PRMSE above this (cm) fails (default: {DEFAULT_PRMSE_CAP_CM:g})')
    ap.add_argument('--param', action='append', default=[], metavar='KEY=VALUE',
                    help='an edit of the base scenario, as campaign --param (e.g. duration=20)')
    ap.add_argument('--report-dir', metavar='DIR2', help='at the end, write the report section, its figures and '
                    'copies of envelope.csv and envelope.json there, as envelope-summary DIR --out DIR2 does '
                    '(default: into DIR)')
    ap.add_argument('--estimate', action='store_true',
                    help="print the plan's size and an upper bound of its time (measured per mode here), run nothing")
    ap.add_argument('--progress-interval', type=float, default=10.0, help=argparse.SUPPRESS)
    add_cluster_options(ap)
    return ap


def _sobol_m(n: int) -> int:
    if n == 0:
        return 0
    if n < 2 or n & (n - 1):
        raise CampaignError(f'--sobol {n}: N must be a power of two, at least 2')
    return n.bit_length() - 1


def config_from_args(args) -> EnvelopeConfig:
    if args.depth < 0 or args.depth > 8:
        raise CampaignError(f'--depth {args.depth}: expected 0..8')
    if args.slice_points < 2:
        raise CampaignError('--slice-points must be at least 2')
    params = dict(parse_param(p) for p in args.param)
    base, raw = base_scenario(args.scenario, params)
    if args.realism:
        raw = apply_realism(raw, args.realism)
    specs = [parse_axis(a) for a in args.axis] or [(a, None, None) for a in DEFAULT_AXES]
    axes = tuple(resolve_axes(specs, raw))
    slices = []
    for s in args.slice:
        parts = [p.strip() for p in s.split(',')]
        if len(parts) != 2:
            raise CampaignError(f"--slice '{s}': expected AXIS,AXIS")
        slices.append(tuple(parts))
    try:
        rule = FailureRule(prmse_cap_cm=args.prmse_cap)
    except ValueError as exc:
        raise CampaignError(str(exc)) from None
    seeds = tuple(parse_seeds(args.seeds))
    gmodes = tuple(parse_names(args.modes, 'modes'))
    check_grid(base, raw, gmodes, args.gain_set, seeds)
    return EnvelopeConfig(args.scenario, base, raw, gmodes, args.gain_set, seeds, axes, args.depth,
                          check_slices(slices, axes), args.slice_points, _sobol_m(args.sobol), rule, params,
                          args.realism)


def describe(cfg: EnvelopeConfig) -> str:
    axes = ', '.join(f'{a.name} {a.lo:g}:{a.hi:g} (nominal {a.nominal:g})' for a in cfg.axes)
    return (f'{PROG}: {cfg.base}, {len(cfg.modes)} modes x {len(cfg.searches())} searches (depth {cfg.depth}), '
            f'{len(cfg.seeds)} seeds per probe; axes: {axes}; at most {cfg.max_runs()} runs')


def print_estimate(cfg: EnvelopeConfig, workers: int) -> None:
    print(describe(cfg), file=sys.stderr)
    print(f'{PROG}: timing each mode on the nominal flight ...', file=sys.stderr)
    e = estimate(cfg, calibrate(cfg), workers)
    cost = ', '.join(f'{m} {c * 1e3:.0f} ms' for m, c in e['cost_s_per_sim_s'].items())
    print(f"{PROG}: plan: at most {e['max_runs']} runs in at most {e['max_rounds']} rounds "
          f"(round 0: {e['round0_runs']} runs; {e['searches']} searches per mode); CPU time per simulated second "
          f"{cost}; at most {format_seconds(e['wall_s'])} on {workers} workers (no early stop counted)")


class Display:
    def __init__(self, out: Path, interval: float):
        self.out, self.interval = out, interval
        self.progress: Progress | None = None
        self.round = None
        self.faults = 0

    def __call__(self, kind, c, row=None):
        if kind == 'round':
            self.round = c
            return
        if kind == 'start':
            r = self.round
            print(f'{PROG}: round {r.number}: {r.probes} probes, {c.total} runs, {c.before} already recorded, '
                  f'{c.to_run} to run', file=sys.stderr)
            self.progress = Progress(c.total, f'{PROG} round {r.number}', 'runs', interval=self.interval,
                                     done_at_start=c.before, failures_name='faults')
        elif kind in ('row', 'tick') and self.progress:
            self.progress.update(c.before + c.done, c.faults, f'{c.diverged} diverged' if c.diverged else '')
            if row is not None and row['status'] == 'fault':
                self.progress.message(f"{PROG}: fault: {row['scenario']}-{row['mode']}-{row['seed']}: {row['reason']}")
        elif kind == 'end':
            self.faults += c.faults
            if self.progress:
                self.progress.close()


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    out = Path(args.out)
    try:
        cfg = config_from_args(args)
        cluster = cluster_options(args)
        workers = args.workers or os.cpu_count() or 1
        if args.estimate:
            print_estimate(cfg, workers)
            return 0
        print(describe(cfg) + f' -> {out}', file=sys.stderr)
        signal.signal(signal.SIGTERM, _sigterm)
        display = Display(out, args.progress_interval)
        env = Envelope(cfg, out, EnvOptions(args.workers, resume=args.resume, **cluster), display)
        rounds = env.run()
    except (CampaignError, AxisError) as exc:
        text = re.sub(r'\s+', ' ', str(exc))
        print(f'{PROG}: error: {text}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; --resume continues', file=sys.stderr)
        return 130
    if env.interrupted:
        print(f'{PROG}: interrupted; --resume continues', file=sys.stderr)
        return 130
    report = Path(args.report_dir) if args.report_dir else out
    write_summary(out, report)
    print(f'{PROG}: done: {len(rounds)} rounds, {sum(r.runs for r in rounds)} runs planned -> '
          f"{out / 'envelope.csv'}; report section {report / 'envelope.md'}", file=sys.stderr)
    return 1 if display.faults else 0


if __name__ == '__main__':
    sys.exit(main())

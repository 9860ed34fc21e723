"""``python -m quad_psmc.cli.scenario list|describe|prepare``: list the scenarios, describe one, or
turn one into per-node parameter files."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_psmc.cli.registry import gain_sets, modes
from quad_psmc.io.config import ConfigError, config_dir
from quad_psmc.io.realism import profile_names
from quad_psmc.io.scenario import load_scenario, prepare, scenario_names
from quad_psmc.ros.scheduling import DEFAULT_PRIORITY, SchedulingError, choose_priority


def _profiles() -> list[str]:
    try:
        return profile_names()
    except ConfigError:
        return []


def _epilog() -> str:
    try:
        scen = ', '.join(scenario_names())
        gains = ', '.join(gain_sets())
    except ConfigError as exc:
        scen = gains = f'(cannot list: {exc})'
    return f"modes: {', '.join(modes())}\nscenarios (config/scenarios/): {scen}\ngain sets: {gains}"


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='scenario', description=' '.join(__doc__.split()).replace('``', ''),
                                 epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('prepare', help='write per-node parameter files for a run', epilog=_epilog(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('scenario', help='a scenario name or a path to a .yaml')
    p.add_argument('--mode', required=True, help=f"the controller: {', '.join(modes())}")
    p.add_argument('--out', required=True)
    p.add_argument('--seed', type=int)
    p.add_argument('--realtime', action='store_true')
    p.add_argument('--rt-priority', type=int, metavar='N',
                   help=f'SCHED_FIFO priority of the plant and the controller (0: the normal scheduler; default: '
                        f'{DEFAULT_PRIORITY} where the system allows it, else 0, with a note in real time)')
    p.add_argument('--preview-points', type=int, help="preview rows (default: the mode's horizon + 1)")
    p.add_argument('--preview-step', type=float, help="preview spacing in s (default: the mode's prediction step)")
    p.add_argument('--gain-set', help='a gain set name or a path to a gain-set YAML (default: tuned)')
    p.add_argument('--realism', metavar='PROFILE', help="a realism profile (config/realism/: "
                   f"{', '.join(_profiles())}) or a .yaml path (default: the scenario's, else ideal)")
    d = sub.add_parser('describe', help='one line: the description, duration and seed of a scenario')
    d.add_argument('scenario')
    d.add_argument('--prefix', default='')
    sub.add_parser('list', help='list the shipped scenarios (config/scenarios/)')
    return ap.parse_args(argv)


def describe(s: dict) -> str:
    return f"{s['description']} ({s['duration']:g} s simulated, seed {s['seed']})"


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.cmd == 'list':
            for f in sorted((config_dir() / 'scenarios').glob('*.yaml')):
                print(f'{f.stem:24s} {load_scenario(str(f))["description"]}')
            return 0
        s = load_scenario(args.scenario)
        if args.cmd == 'describe':
            print(args.prefix + describe(s))
            return 0
        prio, note = choose_priority(args.rt_priority, args.realtime)
        if note:
            print(f'note: {note}', file=sys.stderr)
        nodes = prepare(s, args.mode, Path(args.out), args.seed, args.realtime, args.preview_points,
                        args.preview_step, args.gain_set, sched_priority=prio, realism=args.realism)
        print('\n'.join(nodes))
        return 0
    except (ConfigError, SchedulingError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())

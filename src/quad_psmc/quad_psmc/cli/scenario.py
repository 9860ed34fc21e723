"""``python -m quad_psmc.cli.scenario list|prepare``: list the scenarios, or turn one into per-node parameter files."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_psmc.io.config import ConfigError, config_dir
from quad_psmc.io.scenario import load_scenario, prepare


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='scenario', description=__doc__.split('\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('prepare', help='write per-node parameter files for a run')
    p.add_argument('scenario')
    p.add_argument('--mode', required=True)
    p.add_argument('--out', required=True)
    p.add_argument('--seed', type=int)
    p.add_argument('--realtime', action='store_true')
    p.add_argument('--preview-points', type=int, help="preview rows (default: the mode's horizon + 1)")
    p.add_argument('--preview-step', type=float, help="preview spacing in s (default: the mode's prediction step)")
    p.add_argument('--gain-set')
    sub.add_parser('list', help='list the shipped scenarios')
    args = ap.parse_args(argv)
    try:
        if args.cmd == 'list':
            for f in sorted((config_dir() / 'scenarios').glob('*.yaml')):
                print(f'{f.stem:24s} {load_scenario(str(f))["description"]}')
            return 0
        s = load_scenario(args.scenario)
        nodes = prepare(s, args.mode, Path(args.out), args.seed, args.realtime, args.preview_points,
                        args.preview_step, args.gain_set)
        print('\n'.join(nodes))
        return 0
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())

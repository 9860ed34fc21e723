"""``python -m quad_psmc.cli.registry LIST...`` (modes, loadable-modes, scenarios, study-scenarios,
gain-sets, rt-priority, realism): what this build offers, one line per list asked for (space
separated; ``--sep``), read from the registries so that help texts never list a mode or scenario
that is gone or miss a new one: the controller registry (``controllers.MODES``), the scenario
folder (``config/scenarios/*.yaml``), the gain-set files (``config/controllers/*.yaml``) and the
realism profiles (``config/realism/*.yaml``)."""
from __future__ import annotations

import argparse
import sys

from quad_psmc.controllers import MODES, ModeUnavailable, controller_class
from quad_psmc.io.config import ConfigError, config_dir
from quad_psmc.io.realism import profile_names
from quad_psmc.io.scenario import scenario_names
from quad_psmc.ros.scheduling import DEFAULT_PRIORITY


def modes() -> list[str]:
    return list(MODES)


def gain_sets() -> list[str]:
    return sorted(f.stem for f in (config_dir() / 'controllers').glob('*.yaml'))


def loadable_modes() -> list[str]:
    """The registered modes this build can load (CasADi present, ...); the others on stderr."""
    out = []
    for m in MODES:
        try:
            controller_class(m)
            out.append(m)
        except ModeUnavailable as exc:
            print(f'registry: {exc}; skipped', file=sys.stderr)
    return out


def study_scenarios() -> list[str]:
    """The scenarios of the paper's study (the claims and the report are decided on these)."""
    from quad_psmc.analysis.claims import SCENARIOS   # only when a study's scenarios are asked for
    return list(SCENARIOS)


def rt_priority() -> list[str]:
    """The SCHED_FIFO priority run_scenario.sh asks for by default where allowed (ros/scheduling.py)."""
    return [str(DEFAULT_PRIORITY)]


LISTS = {'modes': modes, 'loadable-modes': loadable_modes, 'scenarios': scenario_names, 'gain-sets': gain_sets,
         'study-scenarios': study_scenarios, 'rt-priority': rt_priority, 'realism': profile_names}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='registry', description=__doc__.split('\n\n')[0].replace('``', ''))
    ap.add_argument('lists', nargs='+', choices=list(LISTS), metavar='LIST', help=f"one of {', '.join(LISTS)}")
    ap.add_argument('--sep', default=' ', help="separator within a line (default: a space)")
    args = ap.parse_args(argv)
    try:
        for name in args.lists:
            print(args.sep.join(LISTS[name]()))
    except ConfigError as exc:
        print(f'registry: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())

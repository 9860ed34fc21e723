"""The campaigns of a study: which runs it flies, in which folders (no ROS, no I/O).

``main``: every scenario x mode x gain set x seed (a scenario without a random element at the
first seed only: one run stands for every seed; under a realism profile with sensor noise every
scenario has one, docs/realism.md). ``sat``: DSMC with its input saturation in
case 2. ``wind-G``: the two wind scenarios at wind force gain G with every mode, the first gain
set only, and ``wind-G-sat`` its saturated DSMC. A gain set whose gains equal an earlier one's
for a mode is not flown for that mode: its runs are the earlier set's (``aliases``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

from quad_psmc.analysis.claims import SCENARIOS, SEED_INDEPENDENT
from quad_psmc.campaign.spec import Plan, build_plan, merge_plans
from quad_psmc.io.config import gain_set
from quad_psmc.io.realism import resolve_realism, seeded

WIND_SCENARIOS = ('case2_square_wind', 'table3_line_wind')
SATURATE = {'controller.dsmc.saturate': True}


@dataclass
class Folder:
    """One campaign folder of the study: its name, its plan, and per mode the gain sets it does
    not fly because they equal another (``{mode: {alias: flown set}}``)."""

    name: str
    plan: Plan
    aliases: dict = field(default_factory=dict)


def unique_sets(mode: str, gain_sets) -> tuple[list[str], dict]:
    """(the gain sets to fly for ``mode``, {alias: the set it equals})."""
    fly, alias, seen = [], {}, {}
    for g in gain_sets:
        key = json.dumps(gain_set(g, mode), sort_keys=True)
        if key in seen:
            alias[g] = seen[key]
        else:
            seen[key] = g
            fly.append(g)
    return fly, alias


def _grid(scenarios, modes, gain_sets, seeds, overrides) -> tuple[Plan | None, dict]:
    plans, aliases = [], {}
    noisy = 'realism' in overrides and seeded(resolve_realism(overrides['realism']))
    for mode in modes:
        fly, aliases[mode] = unique_sets(mode, gain_sets)
        for s in scenarios:
            once = s in SEED_INDEPENDENT and not noisy
            plans.append(build_plan([s], [mode], fly, seeds[:1] if once else seeds, overrides))
    return merge_plans(plans), {m: a for m, a in aliases.items() if a}


def folders(modes, gain_sets, seeds, wind_gains=(), scenarios=SCENARIOS, overrides=None) -> list[Folder]:
    """The study's campaign folders (see the module docstring)."""
    base = dict(overrides or {})
    out = []
    plan, alias = _grid(scenarios, modes, gain_sets, seeds, base)
    out.append(Folder('main', plan, alias))
    if 'dsmc' in modes and 'case2_square_wind' in scenarios:
        plan, alias = _grid(['case2_square_wind'], ['dsmc'], gain_sets, seeds, {**base, **SATURATE})
        out.append(Folder('sat', plan, alias))
    wind = [s for s in WIND_SCENARIOS if s in scenarios]
    for g in wind_gains:
        fg = {**base, 'wind.force_gain': float(g)}
        plan, _ = _grid(wind, modes, list(gain_sets)[:1], seeds, fg)
        out.append(Folder(f'wind-{g:g}', plan))
        if 'dsmc' in modes and 'case2_square_wind' in wind:
            plan, _ = _grid(['case2_square_wind'], ['dsmc'], list(gain_sets)[:1], seeds, {**fg, **SATURATE})
            out.append(Folder(f'wind-{g:g}-sat', plan))
    return out


def with_aliases(runs: list[dict], aliases: dict) -> list[dict]:
    """``runs`` plus, for every alias, copies of the flown set's runs under the alias's name
    (none where the runs already hold the alias's own runs of that mode, as a table may)."""
    out = list(runs)
    present = {(m.get('mode'), m.get('gain_set')) for m in runs}
    for mode, al in aliases.items():
        for alias, flown in al.items():
            if (mode, alias) in present:
                continue
            out += [dict(m, gain_set=alias, aliased_from=flown) for m in runs
                    if m.get('mode') == mode and m.get('gain_set') == flown]
    return out

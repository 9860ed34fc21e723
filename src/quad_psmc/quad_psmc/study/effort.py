"""The effort-weight sensitivity of the verdicts (docs/tuning.md): every claim decided for the sets
tuned by sampler seed 0 at effort weight 0 (``tuned-w0``), 10 (``tuned-s0``, the default) and 30
(``tuned-w30``), side by side, with the claims that read effort, chattering or the input limits
marked. Pure: it reads decided verdicts only.
"""
from __future__ import annotations

from quad_psmc.analysis.verdicts import NOT_TESTED
from quad_psmc.io.config import EFFORT_WEIGHT_SETS
from quad_psmc.study.realism import verdict_cell
from quad_psmc.tuning.objective import W_EFFORT

#: the default weight's set of the same sampler seed as the effort-weight studies
DEFAULT_SET = 'tuned-s0'
#: the claims whose statistic is an effort (CEE, CSE), a chattering measure or an excess over eq. 28
EFFORT_CLAIMS = (1, 5, 7, 8, 14, 15, 17, 18, 19, 20, 21)


def weight_sets(gain_sets) -> list[tuple[float, str]]:
    """(effort weight, gain set) of the study's sets, by weight; empty unless the default set and at
    least one other weight's set are both flown."""
    sets = sorted([(w, g) for w, g in EFFORT_WEIGHT_SETS.items() if g in gain_sets]
                  + ([(W_EFFORT, DEFAULT_SET)] if DEFAULT_SET in gain_sets else []))
    return sets if DEFAULT_SET in gain_sets and len(sets) >= 2 else []


def effort_lines(table: dict) -> list[str]:
    """The section's lines from ``table`` ({gain set: [ClaimVerdict]}); empty without the sets."""
    sets = weight_sets(table)
    if not sets:
        return []
    by = {g: {v.claim.number: v for v in table[g]} for _, g in sets}
    numbers = sorted(set().union(*(set(b) for b in by.values())))
    head = ' | '.join(f'weight {w:g} (`{g}`)' for w, g in sets)
    lines = [f'| # | claim | reads effort or limits | {head} | changes |',
             '|---|---|---|' + '---|' * len(sets) + '---|']
    moved, decided = [], 0
    for n in numbers:
        vs = [by[g].get(n) for _, g in sets]
        known = [v.verdict for v in vs if v is not None and v.verdict != NOT_TESTED]
        both = len(known) >= 2
        decided += both
        change = both and len(set(known)) > 1
        if change:
            moved.append(n)
        text = next(v.claim.text for v in vs if v is not None)
        lines.append(f"| {n} | {text} | {'yes' if n in EFFORT_CLAIMS else 'no'} | "
                     + ' | '.join(verdict_cell(v) for v in vs)
                     + f" | {'**yes**' if change else ('no' if both else '-')} |")
    eff = [n for n in moved if n in EFFORT_CLAIMS]
    intro = [f'Every claim decided for sampler seed 0\'s sets tuned with the effort weight at '
             f"{', '.join(f'{w:g}' for w, _ in sets)} cm per % (the objective of docs/tuning.md; the same "
             'training set and sampler seed; each study\'s budget is in the tuning section\'s table of '
             'studies). A verdict that changes with the weight rests on how the tuner traded tracking '
             'against effort, not on the law alone. Where the studies are not converged (the same table), '
             'a change can also come from where the search happened to be: the weight and the search\'s '
             'luck are not separated at such a budget.', '',
             f'{len(moved)} of the {decided} claims decided for two or more weights change verdict'
             + (f": {', '.join(map(str, moved))}" if moved else '')
             + f'; {len(eff)} of them read effort, chattering or the input limits.', '']
    return intro + lines

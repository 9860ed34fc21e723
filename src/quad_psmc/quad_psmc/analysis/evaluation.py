"""The claims catalogue decided on a set of runs (pure): which runs make one evaluation
instance (a seed of a gain set), every claim's verdict over the instances, at the scenarios'
own wind coupling and again at every other wind force gain flown, and the records written to
``verdicts.json``. The one-seed report and the over-seeds report are the same code: with one
seed every claim rests on one run and has no interval.
"""
from __future__ import annotations

import math
import numbers
import textwrap
from dataclasses import dataclass, field

from quad_psmc.analysis.claims import CATALOGUE, SEED_INDEPENDENT, Claim, Runs, controller_of
from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.verdicts import DIVERGED_VALUE, NOT_TESTED, Decision
from quad_psmc.core.disturbances import DEFAULT_FORCE_GAIN

#: the wind force gain of the shipped scenarios (N s/m)
DEFAULT_GAIN = float(DEFAULT_FORCE_GAIN if not hasattr(DEFAULT_FORCE_GAIN, '__len__') else DEFAULT_FORCE_GAIN[0])
WIND_SCENARIOS = ('case2_square_wind', 'table3_line_wind')


def force_gain(m: dict) -> float:
    """The wind force gain a run was flown at (the scenarios' own when it does not say)."""
    g = m.get('force_gain')
    return DEFAULT_GAIN if g is None else float(g)


def usable(m: dict) -> bool:
    return 'error' not in m and 'steps' in m


def index_runs(runs) -> dict:
    """(gain set, seed, scenario, controller) -> metrics, for the usable runs."""
    return {(m.get('gain_set'), int(m.get('seed') or 0), m.get('scenario'), controller_of(m)): m
            for m in runs if usable(m)}


def instance(index: dict, gain_set: str, seed: int) -> Runs:
    """The runs of one evaluation instance. A scenario without a random element stands for every
    seed with its run at any seed (not under a realism profile whose sensors are seeded); a
    controller not flown at this seed has no run (a claim that needs it has no reading)."""
    fallback = {}
    for (g, _s, scen, c), m in sorted(index.items(), key=lambda kv: kv[0][1]):
        if g == gain_set and scen in SEED_INDEPENDENT and not m.get('realism_seeded'):
            fallback.setdefault((scen, c), m)
    flown = {c for (g, s, _scen, c) in index if g == gain_set and s == seed}

    def get(scenario, controller):
        if flown and controller not in flown:
            return None
        return index.get((gain_set, seed, scenario, controller)) or fallback.get((scenario, controller))
    return Runs(get)


@dataclass
class ClaimVerdict:
    """One claim's verdict for one gain set: the claim, the decision, and the same claim at
    other wind force gains (wind claims only: ``{gain: Decision}``)."""

    claim: Claim
    gain_set: str
    decision: Decision
    by_wind_gain: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return self.decision.verdict

    def record(self) -> dict:
        """The claim's entry of ``verdicts.json``."""
        c, d = self.claim, self.decision
        out = {'number': c.number, 'id': c.id, 'text': c.text, 'paper': {'sentence': c.paper, 'section': c.section},
               'controllers': list(c.controllers), 'beside': list(c.beside), 'statistic': c.statistic,
               'n_runs': d.n_runs, 'median': _num(d.median), 'ci_low': _num(d.ci_low), 'ci_high': _num(d.ci_high),
               'criterion': c.criterion.text(), 'verdict': d.verdict, 'basis': c.basis, 'caveats': list(d.caveats),
               'beside_medians': {k: _num(v) for k, v in d.beside.items()}}
        if self.by_wind_gain:
            out['by_wind_gain'] = {f'{g:g}': {'verdict': x.verdict, 'median': _num(x.median), 'n_runs': x.n_runs,
                                              'ci_low': _num(x.ci_low), 'ci_high': _num(x.ci_high)}
                                   for g, x in sorted(self.by_wind_gain.items())}
        return out


def _num(v):
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    if abs(v) >= DIVERGED_VALUE:
        return 'diverged' if v > 0 else '-diverged'
    return float(v)


def readings(claim: Claim, index: dict, gain_set: str, seeds) -> list:
    return [claim.read(instance(index, gain_set, s)) for s in seeds]


def _at_gain(runs, gain: float) -> list:
    """The runs a wind claim reads at ``gain``: the wind scenarios' runs at that gain, the
    others' at the scenarios' own."""
    return [m for m in runs if force_gain(m) == gain or (m.get('scenario') not in WIND_SCENARIOS
                                                          and force_gain(m) == DEFAULT_GAIN)]


def evaluate(runs, gain_set: str, seeds=None, claims=CATALOGUE, n_boot: int = 10000) -> list[ClaimVerdict]:
    """Every claim of ``claims`` decided on ``runs`` (metrics dicts) of ``gain_set``, over
    ``seeds`` (default: every seed of those runs)."""
    runs = list(runs)
    seeds = sorted({int(m.get('seed') or 0) for m in runs if m.get('gain_set') == gain_set}) if seeds is None \
        else list(seeds)
    gains = sorted({force_gain(m) for m in runs if m.get('scenario') in WIND_SCENARIOS
                    and m.get('gain_set') == gain_set} - {DEFAULT_GAIN})
    main = index_runs(_at_gain(runs, DEFAULT_GAIN))
    other = {g: index_runs(_at_gain(runs, g)) for g in gains}
    out = []
    for c in claims:
        v = ClaimVerdict(c, gain_set, c.decide(readings(c, main, gain_set, seeds), n_boot=n_boot))
        if c.wind and gains:
            v.by_wind_gain = {DEFAULT_GAIN: v.decision}
            v.by_wind_gain.update({g: c.decide(readings(c, other[g], gain_set, seeds), n_boot=n_boot)
                                   for g in gains})
            decided = {x.verdict for x in v.by_wind_gain.values() if x.verdict != NOT_TESTED}
            if len(decided) > 1:
                v.decision.caveats.append('depends on the wind coupling: ' + ', '.join(
                    f'{x.verdict} at {g:g} N s/m' for g, x in sorted(v.by_wind_gain.items())))
        out.append(v)
    return out


def value_text(v, unit: str = '') -> str:
    """A statistic as the reports print it (a diverged run's sentinel is 'diverged')."""
    if isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) \
            and abs(v) >= DIVERGED_VALUE:
        return 'diverged' if v > 0 else '-diverged'
    return fmt_sig(v, 3, strip=True, nonfinite='-', none='-', unit=unit)


def number_text(d: Decision, unit: str = '') -> str:
    """'0.42 [0.38, 0.47] (n = 20)', or '0.42 (n = 1)' for one run."""
    if d.median is None:
        return '-'
    ci = f' [{value_text(d.ci_low)}, {value_text(d.ci_high)}]' if d.ci_low is not None else ''
    return f'{value_text(d.median, unit)}{ci} (n = {d.n_runs})'


def sentences(verdicts, width: int = 100) -> list[str]:
    """One sentence per decided claim, wrapped to ``width``: the claim, where the paper makes
    it, the verdict (with the claim's basis: 'by construction' or 'calibrated') and the number that
    decides it. Claims not tested are left out."""
    out = []
    for v in verdicts:
        if v.verdict == NOT_TESTED:
            continue
        c = v.claim
        basis = f' ({c.basis})' if c.basis else ''     # 'by construction', 'calibrated', as the report marks it
        text = (f'{c.number}. {c.text} ({c.section}): {v.verdict.upper()}{basis}: {c.statistic} '
                f'{number_text(v.decision, c.criterion.unit)}, criterion {c.criterion.text()}')
        out += textwrap.wrap(text, width, initial_indent='- ', subsequent_indent='  ')
    return out


def records(table: dict) -> dict:
    """``verdicts.json``: {gain set: [claim record, ...]}."""
    return {g: [v.record() for v in vs] for g, vs in table.items()}


__all__ = ['ClaimVerdict', 'DEFAULT_GAIN', 'evaluate', 'force_gain', 'index_runs', 'instance', 'number_text',
           'records', 'sentences', 'value_text']

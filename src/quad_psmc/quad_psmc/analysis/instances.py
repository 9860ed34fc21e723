"""Verdicts over tuning instances (pure): a claim decided on several tuned gain sets at once.

Tuning is a random factor: each sampler seed of the tuner gives its own tuned instance (gain sets
``tuned-s0`` ... ``tuned-s4``), and a verdict of one instance may not survive another. For one
claim, ``instances`` holds one sequence per instance of the claim's per-evaluation-seed values
(e.g. PSMC's PRMSE over DSMC's, seed by seed) and ``meets(x)`` says whether a value of the
statistic satisfies the claim's criterion. Then:

- *pooled*: the two-level bootstrap interval (instance x evaluation seed) of the statistic over
  all instances; holds when the whole interval meets the criterion, does not hold when none of it
  does (checked at both ends and the median), inconclusive otherwise;
- *per instance*: the same rule on the instance's own seed bootstrap interval;
- the claim **holds** only if it holds pooled AND for at least ``min_instances`` of the instances
  (4 of 5), **does not hold** if it does not hold pooled and for at least as many, and **depends on
  the tuning** otherwise;
- P(the claim holds for a tuned instance): the share of instances whose statistic meets the
  criterion, with its interval from the two-level bootstrap (instances and their seeds resampled);
- the spread: the lowest and highest instance statistic.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_psmc.analysis.bootstrap import bootstrap_ci, hierarchical_ci, hierarchical_resamples
from quad_psmc.analysis.claims import CATALOGUE
from quad_psmc.analysis.evaluation import DEFAULT_GAIN, force_gain, index_runs, readings, value_text

HOLDS, NOT_HOLDS, INCONCLUSIVE, DEPENDS = 'holds', 'does not hold', 'inconclusive', 'depends on the tuning'
NOT_TESTED = 'not tested'   # no instance has a reading of the claim
MIN_INSTANCES = 4           # of 5: the instances a claim must hold for (or fail for) besides pooled
#: the gain sets that are tuning instances (io.config: tuned-s0 ... tuned-s4)
INSTANCE_PREFIX = 'tuned-s'


@dataclass
class InstanceVerdict:
    """One claim's verdict over tuning instances and the numbers behind it (module docstring)."""
    verdict: str                           # HOLDS, NOT_HOLDS or DEPENDS (NOT_TESTED: no reading)
    pooled: str                            # HOLDS, NOT_HOLDS or INCONCLUSIVE (NOT_TESTED: no reading)
    pooled_value: float
    pooled_ci: tuple
    per_instance: list = field(default_factory=list)    # each instance's HOLDS / NOT_HOLDS / INCONCLUSIVE
    values: list = field(default_factory=list)          # each instance's statistic
    p_holds: float = math.nan                           # share of instances whose statistic meets
    p_ci: tuple = (math.nan, math.nan)
    spread: tuple = (math.nan, math.nan)                # lowest and highest instance statistic
    n_instances: int = 0
    min_instances: int = MIN_INSTANCES


def interval_verdict(lo: float, mid: float, hi: float, meets) -> str:
    """HOLDS when the interval's ends and middle all meet the criterion, NOT_HOLDS when none does."""
    if not all(math.isfinite(v) for v in (lo, mid, hi)):
        return INCONCLUSIVE
    ok = [bool(meets(v)) for v in (lo, mid, hi)]
    return HOLDS if all(ok) else NOT_HOLDS if not any(ok) else INCONCLUSIVE


def instance_verdict(instances, meets, statistic=np.median, min_instances: int = MIN_INSTANCES,
                     level: float = 0.95, n_boot: int = 4000, seed: int = 0) -> InstanceVerdict:
    """The verdict of one claim over tuning instances (module docstring)."""
    groups = [np.asarray(v, float)[np.isfinite(np.asarray(v, float))] for v in instances]
    groups = [g for g in groups if len(g)]
    if not groups:   # nothing to decide on: not a verdict about the tuning
        return InstanceVerdict(NOT_TESTED, NOT_TESTED, math.nan, (math.nan, math.nan))
    pooled_value = float(statistic(np.concatenate(groups)))
    lo, hi = hierarchical_ci(groups, statistic, level, n_boot, seed)
    pooled = interval_verdict(lo, pooled_value, hi, meets)
    per, values = [], []
    for g in groups:
        v = float(statistic(g))
        a, b = bootstrap_ci(g, statistic, level, n_boot, seed)
        per.append(interval_verdict(a, v, b, meets))
        values.append(v)
    res = hierarchical_resamples(groups, statistic, n_boot, seed)
    shares = np.mean(np.vectorize(lambda x: bool(meets(x)))(res), axis=1)
    p_lo, p_hi = np.percentile(shares, [50 * (1 - level), 50 * (1 + level)])
    need = min(min_instances, len(groups))
    if pooled == HOLDS and per.count(HOLDS) >= need:
        verdict = HOLDS
    elif pooled == NOT_HOLDS and per.count(NOT_HOLDS) >= need:
        verdict = NOT_HOLDS
    else:
        verdict = DEPENDS
    return InstanceVerdict(verdict, pooled, pooled_value, (lo, hi), per, values,
                           float(np.mean([bool(meets(v)) for v in values])), (float(p_lo), float(p_hi)),
                           (min(values), max(values)), len(groups), need)


def verdict_line(name: str, v: InstanceVerdict, fmt=lambda x: f'{x:.3g}') -> str:
    """One sentence per claim: verdict, pooled interval, per-instance count, P(holds), spread."""
    return (f'{name}: **{v.verdict}** (pooled {v.pooled}: {fmt(v.pooled_value)} [{fmt(v.pooled_ci[0])}, '
            f'{fmt(v.pooled_ci[1])}]; holds for {v.per_instance.count(HOLDS)} of {v.n_instances} instances, '
            f'needs {v.min_instances}; P(holds for a tuned instance) {v.p_holds:.2f} '
            f'[{v.p_ci[0]:.2f}, {v.p_ci[1]:.2f}]; instances span {fmt(v.spread[0])} to {fmt(v.spread[1])})')


def instance_values(rows, instances, value_of) -> list[list[float]]:
    """Per tuning instance (gain set name, e.g. ``tuned-s0`` ... ``tuned-s4``) the claim's values over
    evaluation seeds: ``value_of(seed_rows)`` of each seed's rows of that gain set (rows: dicts with
    ``gain_set`` and ``seed``, e.g. campaign rows), seeds in ascending order; a value of None drops
    that seed."""
    out = []
    for name in instances:
        mine: dict = {}
        for r in rows:
            if r.get('gain_set') == name:
                mine.setdefault(int(r['seed']), []).append(r)
        vals = [value_of(mine[s]) for s in sorted(mine)]
        out.append([float(v) for v in vals if v is not None])
    return out


def instance_claims(runs, instances, seeds=None, claims=None, n_boot: int = 4000) -> list:
    """Every claim of the catalogue decided over the tuning ``instances`` (gain set names, e.g.
    ``tuned-s0`` ... ``tuned-s4``) of ``runs`` (metrics dicts, the study's runs): per claim its
    readings over ``seeds`` for each instance (at the scenarios' own wind coupling), then
    :func:`instance_verdict` with the claim's criterion. Returns ``[(claim, InstanceVerdict)]``."""
    claims = CATALOGUE if claims is None else claims
    runs = [m for m in runs if force_gain(m) == DEFAULT_GAIN]
    index = index_runs(runs)
    out = []
    for c in claims:
        groups = []
        for g in instances:
            mine = sorted({int(m.get('seed') or 0) for m in runs if m.get('gain_set') == g}) if seeds is None \
                else list(seeds)
            # a reading where the claim's condition never occurred is not a number of the claim
            groups.append([r.value for r in readings(c, index, g, mine)
                           if r.value is not None and r.not_tested is None])
        out.append((c, instance_verdict(groups, c.criterion.meets, n_boot=n_boot)))
    return out


def instance_lines(decided, instances) -> list[str]:
    """The report section: the rule, then one row per claim."""
    lines = [f'Each claim decided on the tuning instances {", ".join(f"`{g}`" for g in instances)} (one per '
             'sampler seed of the tuner; analysis/instances.py): it **holds** only if it holds pooled (the '
             'two-level bootstrap interval, instance x evaluation seed, meets the criterion) and for at least '
             f'{min(MIN_INSTANCES, len(instances))} of the {len(instances)} instances (each on its own seed '
             'interval), **does not hold** if it fails pooled and for as many, and **depends on the tuning** '
             'otherwise. P(holds): the share of instances whose median meets the criterion, with its two-level '
             'bootstrap interval; spread: the lowest and highest instance median. Only the criterion is read here: '
             'equivalence and vacuity are decided per gain set in the tables above.', '',
             '| claim | criterion | verdict | pooled median [95 %] | holds for | P(holds) [95 %] | spread |',
             '|---|---|---|---|---|---|---|']
    for c, v in decided:
        if not v.n_instances:
            lines.append(f'| {c.number} {c.id} | {c.criterion.text()} | not tested | - | - | - | - |')
            continue
        lines.append(f'| {c.number} {c.id} | {c.criterion.text()} | {v.verdict} | {value_text(v.pooled_value)} '
                     f'[{value_text(v.pooled_ci[0])}, {value_text(v.pooled_ci[1])}] | '
                     f'{v.per_instance.count(HOLDS)} of {v.n_instances} (needs {v.min_instances}) | {v.p_holds:.2f} '
                     f'[{v.p_ci[0]:.2f}, {v.p_ci[1]:.2f}] | {value_text(v.spread[0])} to {value_text(v.spread[1])} |')
    return lines


def instance_records(decided, instances) -> dict:
    """``verdicts.json``'s ``instances`` entry: per claim the verdict over the instances and its numbers."""
    def num(x):
        return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None
    return {'gain_sets': list(instances), 'min_instances_rule': MIN_INSTANCES, 'claims': [
        {'number': c.number, 'id': c.id, 'criterion': c.criterion.text(), 'verdict': v.verdict, 'pooled': v.pooled,
         'pooled_median': num(v.pooled_value), 'pooled_ci': [num(x) for x in v.pooled_ci],
         'per_instance': list(v.per_instance), 'instance_medians': [num(x) for x in v.values],
         'p_holds': num(v.p_holds), 'p_ci': [num(x) for x in v.p_ci], 'n_instances': v.n_instances,
         'min_instances': v.min_instances} for c, v in decided]} if decided else {}

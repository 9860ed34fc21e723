"""How a claim's readings become a verdict (pure): criteria, the six verdict classes, the
bootstrap interval over independent runs, equivalence, and the vacuous and not-tested cases.

A claim is read once per evaluation instance (a seed of a gain set): a :class:`Reading` is one
number (the claim's statistic) plus what it rests on. :func:`decide` turns the readings into a
:class:`Decision`. Over several independent runs the number is the median with a 95 %
percentile-bootstrap interval; over one run (a deterministic scenario, or the one-seed report)
it is that run's value and there is no interval.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_psmc.analysis.bootstrap import bootstrap_ci

#: a diverged run's statistic: larger than any real value, so it sorts as the worst
DIVERGED_VALUE = 1e12

HOLDS, FAILS, EQUIVALENT = 'holds', 'does not hold', 'equivalent'
INCONCLUSIVE, NOT_TESTED, VACUOUS = 'inconclusive', 'not tested', 'vacuous'
#: the verdict classes in the order the report defines them, with their meaning
VERDICTS = {
    HOLDS: 'the whole 95 % interval of the statistic (one run: its value) meets the criterion',
    FAILS: 'the whole 95 % interval (one run: its value) is on the other side of the criterion',
    EQUIVALENT: 'the 90 % interval (one run: its value) lies inside the equivalence margin around the '
                'threshold: the controllers compared do the same, within the margin',
    INCONCLUSIVE: 'the 95 % interval straddles the threshold',
    NOT_TESTED: 'the condition the claim is about never occurred, or the runs it needs are missing',
    VACUOUS: 'the claim would hold, but it rests on diverged or rescued runs in at least half of the '
             'readings (a loop that diverges exceeds every limit; a rival that diverges loses every '
             'comparison; a rescued MPC run was flown by the rescue law)',
}
#: share of readings resting on diverged or rescued runs from which a holding claim is vacuous
VACUOUS_SHARE = 0.5


@dataclass(frozen=True)
class Criterion:
    """What the statistic must do for the claim to hold.

    Parameters
    ----------
    op : str
        ``'<'``, ``'>'`` or ``'in'`` (inside ``threshold = (lo, hi)``, both ends included).
    threshold : float or tuple of float
        The value the statistic is compared with.
    unit : str
        The statistic's unit ('' for ratios and fractions).
    margin : float or None
        Equivalence margin, relative to the threshold: the claim is *equivalent* when the 90 %
        interval lies inside ``threshold * (1 -/+ margin)``. None: no equivalence class.
    """

    op: str
    threshold: float | tuple
    unit: str = ''
    margin: float | None = None

    def __post_init__(self):
        if self.op not in ('<', '>', 'in'):
            raise ValueError(f"criterion op must be '<', '>' or 'in', got {self.op!r}")
        if (self.op == 'in') != isinstance(self.threshold, tuple):
            raise ValueError("criterion 'in' takes a (lo, hi) threshold, '<' and '>' a number")
        if self.margin is not None and (self.op == 'in' or not 0 < self.margin < 1 or self.threshold == 0):
            raise ValueError('an equivalence margin needs a one-sided criterion, a non-zero threshold and 0 < m < 1')

    def meets(self, v: float) -> bool:
        if self.op == 'in':
            return self.threshold[0] <= v <= self.threshold[1]
        return v < self.threshold if self.op == '<' else v > self.threshold

    def band(self) -> tuple[float, float] | None:
        """The equivalence band, or None."""
        if self.margin is None:
            return None
        a, b = self.threshold * (1 - self.margin), self.threshold * (1 + self.margin)
        return (min(a, b), max(a, b))

    def text(self) -> str:
        u = f' {self.unit}' if self.unit else ''
        if self.op == 'in':
            return f'in [{self.threshold[0]:g}, {self.threshold[1]:g}]{u}'
        out = f'{self.op} {self.threshold:g}{u}'
        if self.margin is not None:
            out += f' (equivalent within +/-{self.margin:.0%})'
        return out


@dataclass
class Reading:
    """One evaluation instance's reading of a claim.

    ``value``: the statistic (None: the runs it needs are missing). ``runs``: identities of the
    runs it read (independent runs are counted from them). ``beside``: numbers shown beside the
    statistic. ``vacuous``: why this reading rests on diverged or rescued runs. ``not_tested``:
    why the condition the claim is about did not occur in these runs.
    """

    value: float | None = None
    runs: tuple = ()
    beside: dict = field(default_factory=dict)
    vacuous: str | None = None
    not_tested: str | None = None


@dataclass
class Decision:
    """A verdict with the numbers that decide it (``ci_low``/``ci_high`` None for one run)."""

    verdict: str
    n_runs: int = 0
    n_readings: int = 0
    median: float | None = None
    ci_low: float | None = None
    ci_high: float | None = None
    values: list = field(default_factory=list)
    beside: dict = field(default_factory=dict)
    caveats: list = field(default_factory=list)


def independent_runs(readings) -> int:
    """How many different sets of runs the readings read (a seed twin is the same run)."""
    return len({tuple(sorted(r.runs, key=str)) for r in readings})


def _classify(c: Criterion, point: float, lo: float, hi: float, lo90: float, hi90: float) -> str:
    band = c.band()
    if band is not None and band[0] <= lo90 and hi90 <= band[1]:
        return EQUIVALENT
    if c.meets(lo) and c.meets(hi) and (c.op != 'in' or c.meets(point)):
        return HOLDS
    if c.op == 'in':
        lo_t, hi_t = c.threshold
        return FAILS if hi < lo_t or lo > hi_t else INCONCLUSIVE
    if not c.meets(lo) and not c.meets(hi) and lo != c.threshold and hi != c.threshold:
        return FAILS
    return INCONCLUSIVE


def _beside_medians(readings) -> dict:
    keys = list(dict.fromkeys(k for r in readings for k in r.beside))
    out = {}
    for k in keys:
        v = [r.beside[k] for r in readings if isinstance(r.beside.get(k), (int, float)) and math.isfinite(r.beside[k])]
        if v:
            out[k] = float(np.median(np.clip(v, -DIVERGED_VALUE, DIVERGED_VALUE)))
    return out


def decide(readings, criterion: Criterion, n_boot: int = 10000, boot_seed: int = 0) -> Decision:
    """The verdict of a claim from its readings (see :data:`VERDICTS`).

    Readings whose runs are missing (``value`` None) are left out; so are readings where the
    condition did not occur (``not_tested``): when no reading is left the claim is *not tested*.
    One independent run: its value decides, without an interval. More: the median with a 95 %
    percentile-bootstrap interval (``n_boot`` resamples, generator seed ``boot_seed``), and the
    90 % interval for equivalence. A holding or equivalent claim whose readings rest on diverged
    or rescued runs in at least half the cases is *vacuous*.
    """
    readings = list(readings)
    tested = [r for r in readings if r.value is not None and r.not_tested is None]
    untested = [r.not_tested for r in readings if r.value is not None and r.not_tested is not None]
    missing = sum(r.value is None for r in readings)
    if not tested:
        why = untested[0] if untested else 'the runs it needs are missing or failed'
        return Decision(NOT_TESTED, n_readings=len(readings), caveats=[why])
    groups = {}                    # one reading per independent run set: a repeated run is one sample
    for r in tested:
        groups.setdefault(tuple(sorted(r.runs, key=str)), r)
    x = np.array([_sample(r.value, criterion) for r in groups.values()], dtype=float)
    n_runs = len(groups)
    point = float(np.median(x))
    d = Decision('', n_runs=n_runs, n_readings=len(tested), median=point, values=x.tolist(),
                 beside=_beside_medians(tested))
    if n_runs == 1:
        d.verdict = _classify(criterion, point, point, point, point, point)
    else:
        lo, hi = bootstrap_ci(x, np.median, 0.95, n_boot, boot_seed)
        lo90, hi90 = bootstrap_ci(x, np.median, 0.90, n_boot, boot_seed)
        d.ci_low, d.ci_high = lo, hi
        d.verdict = _classify(criterion, point, lo, hi, lo90, hi90)
    resting = [r.vacuous for r in groups.values() if r.vacuous]
    if resting:
        share = len(resting) / len(groups)
        if d.verdict in (HOLDS, EQUIVALENT) and share >= VACUOUS_SHARE:
            d.verdict = VACUOUS
        what = 'runs' if len(groups) > 1 else 'run'
        d.caveats.append(f'{len(resting)} of {len(groups)} independent {what} rest on diverged or rescued runs '
                         f'({resting[0]})')
    if untested:
        d.caveats.append(f'{len(untested)} of {len(untested) + len(tested)} readings left out: {untested[0]}')
    if missing:
        d.caveats.append(f'{missing} of {len(readings)} seeds have no reading (a run it needs is missing)')
    return d


def _sample(v: float, c: Criterion) -> float:
    """A reading's value as a bootstrap sample: clipped to the divergence sentinel; a NaN (a
    number that could not be computed) on the failing side of the criterion."""
    if math.isnan(v):
        return -DIVERGED_VALUE if c.op == '>' else DIVERGED_VALUE
    return min(max(float(v), -DIVERGED_VALUE), DIVERGED_VALUE)

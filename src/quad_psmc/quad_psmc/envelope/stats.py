"""Survival per probe and one-factor failure boundaries with their intervals. Pure (numpy only).

Along one axis and one direction away from the scenario's nominal value, write ``s`` for the
distance from the nominal value (``s = 0`` is the scenario as given). Survival ``p(s)`` is assumed
to fall as ``s`` grows. The **boundary** is where ``p`` crosses 1/2:

- estimate: the first probe (in ``s``) whose observed survival is below 1/2, linearly interpolated
  with the probe before it (the nominal one at ``s = 0`` included);
- 95 % interval ``[L, U]``: ``L`` is the farthest probe below the estimate whose Wilson interval lies
  above 1/2, ``U`` the nearest probe above it whose Wilson interval lies below 1/2. Each end is a
  one-sided 97.5 % statement about one probe, so under the monotone assumption the pair covers the
  boundary with at least 95 % (Bonferroni; the adaptive choice of probes is not corrected for).
  Without such a probe an end is open: ``L = -inf`` (not even the nominal value survives clearly),
  ``U = +inf`` (no probe fails clearly: the boundary may lie beyond the range).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: the two-sided 95 % normal quantile
Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n <= 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f'wilson: need 0 <= k <= n, got k={k}, n={n}')
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # at k = 0 and k = n an end is 0 or 1 exactly (rounding would put it a hair inside)
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


class SurvivalShare:
    """The share of ``survived`` runs of ``n`` and its Wilson interval (a class with those fields)."""

    @property
    def frac(self) -> float:
        return self.survived / self.n if self.n else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        return wilson(self.survived, self.n)


@dataclass(frozen=True)
class Survival(SurvivalShare):
    """One probe's survival over its seeds (faults left out)."""
    s: float            # distance from the nominal value along the search direction
    survived: int
    n: int

    @property
    def clearly_survives(self) -> bool:
        return self.n > 0 and self.interval[0] > 0.5

    @property
    def clearly_fails(self) -> bool:
        return self.n > 0 and self.interval[1] < 0.5


@dataclass(frozen=True)
class Boundary:
    """A one-factor boundary in distance ``s`` from the nominal value (see the module docstring)."""
    estimate: float | None      # None: no probe's survival is below 1/2 (beyond the range)
    low: float                  # -inf: open
    high: float                 # +inf: open
    probes: int

    @property
    def censored(self) -> bool:
        return self.estimate is None

    def beyond(self, other: Boundary) -> bool:
        """This boundary's interval lies entirely farther from the nominal value than ``other``'s."""
        return self.low > other.high

    def within(self, other: Boundary) -> bool:
        return self.high < other.low


def boundary(points) -> Boundary:
    """The boundary of the probes ``points`` (``Survival``; the nominal one at ``s = 0`` included)."""
    pts = sorted((p for p in points if p.n > 0), key=lambda p: p.s)
    est = None
    for i, p in enumerate(pts):
        if p.frac < 0.5:
            if i == 0:
                est = p.s
            else:
                a = pts[i - 1]
                est = a.s + (p.s - a.s) * (a.frac - 0.5) / (a.frac - p.frac)
            break
    below = [p.s for p in pts if p.clearly_survives and (est is None or p.s <= est)]
    above = [p.s for p in pts if p.clearly_fails and est is not None and p.s >= est]
    low = max(below) if below else -math.inf
    high = min(above) if above else math.inf
    return Boundary(est, low, high, len(pts))


def compare(psmc: Boundary, rival: Boundary) -> str:
    """``holds`` (PSMC's interval beyond the rival's), ``does not hold`` (within it),
    ``not tested`` (neither fails within the range) or ``inconclusive`` (the intervals overlap)."""
    if psmc.censored and rival.censored:
        return 'not tested'
    if psmc.beyond(rival):
        return 'holds'
    if psmc.within(rival):
        return 'does not hold'
    return 'inconclusive'

"""Tuning search spaces, declared next to each control law (``SEARCH_SPACE`` in its module).

A space maps a parameter name to a :class:`Range`: the gain it sets (``key``), the entries of a
vector gain it sets together (``index``: channels x=0, y=1, z=2, phi=3, theta=4, psi=5 for the
sliding-mode laws, the 12 state weights for NMPC's ``Q``), its bounds and whether it is searched
on a log scale. ``tied`` sets other gains from the same value (PSMC's ``Wt = 10 Ws``, as in both
the paper's and the hand-tuned set). Gains not in the space keep the base set's value (the hand
set: the solver structure, filters, tilt limits). Pure: no optimiser is imported here.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    key: str
    index: tuple | None      # None: a scalar gain
    low: float
    high: float
    log: bool = True
    tied: tuple = ()         # ((gain key, factor), ...) set to factor * value on the same entries

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f'range of {self.key}: need low < high, got [{self.low}, {self.high}]')
        if self.log and self.low <= 0:
            raise ValueError(f'range of {self.key}: a log range needs low > 0')

    def contains(self, v: float) -> bool:
        return self.low <= v <= self.high


def apply_values(base: dict, space: dict, values: dict) -> dict:
    """``base`` gains with every parameter of ``space`` set from ``values`` (name -> float)."""
    g = copy.deepcopy(dict(base))
    for name, r in space.items():
        v = float(values[name])
        for key, factor in ((r.key, 1.0),) + tuple(r.tied):
            if r.index is None:
                g[key] = v * factor
            else:
                vec = [float(a) for a in g[key]]
                for i in r.index:
                    vec[i] = v * factor
                g[key] = vec
    return g


def values_of(gains: dict, space: dict) -> dict:
    """The parameter values a gain dict holds (the first entry of each group), name -> float."""
    out = {}
    for name, r in space.items():
        v = gains[r.key]
        out[name] = float(v if r.index is None else v[r.index[0]])
    return out


def outside(gains: dict, space: dict) -> list[str]:
    """The entries of ``gains`` the space cannot represent: out of range, or a group whose
    entries differ (one-line descriptions; empty when the set is a point of the space)."""
    bad = []
    for name, r in space.items():
        v = gains[r.key]
        vals = [float(v)] if r.index is None else [float(v[i]) for i in r.index]
        if len(set(vals)) > 1:
            bad.append(f'{name}: entries {vals} differ')
        bad += [f'{name}: {x:g} outside [{r.low:g}, {r.high:g}]' for x in vals if not r.contains(x)]
        for key, factor in r.tied:
            tv = [float(gains[key][i]) for i in (r.index or ())] if r.index else [float(gains[key])]
            if any(not math.isclose(a, factor * vals[0], rel_tol=1e-9) for a in tv):
                bad.append(f'{name}: {key} {tv} is not {factor:g} x {vals[0]:g}')
    return bad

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


@dataclass(frozen=True)
class Choice:
    """A structural gain searched over a list of values (the MPCs' solver, step, horizon,
    integrator): a categorical parameter, set as it is."""
    key: str
    options: tuple

    def __post_init__(self):
        if len(self.options) < 2 or len(set(self.options)) != len(self.options):
            raise ValueError(f'choice of {self.key}: need two or more distinct options, got {self.options}')

    def contains(self, v) -> bool:
        return v in self.options


def apply_values(base: dict, space: dict, values: dict) -> dict:
    """``base`` gains with every parameter of ``space`` set from ``values`` (name -> value)."""
    g = copy.deepcopy(dict(base))
    for name, r in space.items():
        if isinstance(r, Choice):
            g[r.key] = values[name]
            continue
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
        out[name] = v if isinstance(r, Choice) else float(v if r.index is None else v[r.index[0]])
    return out


def outside(gains: dict, space: dict) -> list[str]:
    """The entries of ``gains`` the space cannot represent: out of range, or a group whose
    entries differ (one-line descriptions; empty when the set is a point of the space)."""
    bad = []
    for name, r in space.items():
        v = gains[r.key]
        if isinstance(r, Choice):
            bad += [] if r.contains(v) else [f'{name}: {v!r} not one of {list(r.options)}']
            continue
        vals = [float(v)] if r.index is None else [float(v[i]) for i in r.index]
        if len(set(vals)) > 1:
            bad.append(f'{name}: entries {vals} differ')
        bad += [f'{name}: {x:g} outside [{r.low:g}, {r.high:g}]' for x in vals if not r.contains(x)]
        for key, factor in r.tied:
            tv = [float(gains[key][i]) for i in (r.index or ())] if r.index else [float(gains[key])]
            if any(not math.isclose(a, factor * vals[0], rel_tol=1e-9) for a in tv):
                bad.append(f'{name}: {key} {tv} is not {factor:g} x {vals[0]:g}')
    return bad


#: The MPCs' structure, searched beside their weights at a per-step compute cap (tuning.compute):
#: 2 x 3 x 3 x 2 = 36 structures, so at most 36 solver compiles per law (about 10 s each at -O1),
#: each cached on disk by controllers.ocp.cache. Both the hand set (rti, 50 ms, N 15, rk4) and the
#: paper's (fatrop, 10 ms, N 15, rk4 for NMPC and euler for PSMC) are points of it.
MPC_STRUCTURE = {
    'solver': Choice('solver', ('rti', 'fatrop')),
    'prediction_step': Choice('prediction_step', (0.01, 0.02, 0.05)),
    'horizon': Choice('horizon', (10, 15, 20)),
    'integrator': Choice('integrator', ('rk4', 'euler')),
}

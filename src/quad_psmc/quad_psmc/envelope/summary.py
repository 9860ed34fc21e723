"""What an envelope found, from ``DIR/envelope.csv`` and ``DIR/envelope.json`` alone. Pure.

Per probe and controller: survival over the seeds with its Wilson interval, the runs whose command
left eq. 28, the median PRMSE (failed runs counted as infinite). Per axis, direction and
controller: the one-factor boundary (``stats.boundary``) over every probe that moves that axis
alone (the searches' probes, and slice points that happen to lie on the axis). Per slice: survival
and median-PRMSE grids. Per controller: Sobol indices of failure and of the capped PRMSE.
"""
from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_psmc.envelope.design import EnvelopeConfig
from quad_psmc.envelope.runner import META_NAME
from quad_psmc.envelope.sobol import Indices, indices
from quad_psmc.envelope.stats import Boundary, Survival, SurvivalShare, boundary, compare
from quad_psmc.envelope.table import CSV_NAME, read_rows

RIVALS = ('dsmc', 'nmpc')
CLAIMED = 'psmc'


@dataclass
class ProbeStat(SurvivalShare):
    probe: str
    mode: str
    kind: str
    values: dict
    survived: int = 0
    n: int = 0
    faults: int = 0
    cmd_outside: int = 0
    prmse: list = field(default_factory=list)
    #: the PRMSE (cm) of every run that flew to its end, whatever the cap decided
    finished_prmse: list = field(default_factory=list)
    unfinished: int = 0      # runs that did not fly to their end (diverged, a lost estimate)

    @property
    def median_prmse(self) -> float:
        return float(np.median(self.prmse)) if self.prmse else math.nan


def load(folder: Path) -> tuple[EnvelopeConfig, list[dict]]:
    folder = Path(folder)
    cfg = EnvelopeConfig.from_dict(json.loads((folder / META_NAME).read_text()))
    return cfg, read_rows(folder / CSV_NAME)


def probe_stats(cfg: EnvelopeConfig, rows) -> dict[tuple, ProbeStat]:
    """(probe, mode) -> its statistics, re-deciding each run's outcome with the envelope's rule."""
    out: dict[tuple, ProbeStat] = {}
    for r in rows:
        key = (r['probe'], r['mode'])
        st = out.get(key)
        if st is None:
            st = out[key] = ProbeStat(r['probe'], r['mode'], r['kind'], {a.name: r[f'x.{a.name}'] for a in cfg.axes})
        failed = cfg.failure.failed(r)
        if failed is None:
            st.faults += 1
            continue
        st.n += 1
        st.survived += not failed
        st.cmd_outside += bool(cfg.failure.cmd_outside(r))
        st.prmse.append(math.inf if failed else float(r['prmse_cm']))
        if r.get('status') == 'finished':
            st.finished_prmse.append(float(r['prmse_cm']))
        else:
            st.unfinished += 1
    return out


@dataclass
class AxisBoundary:
    axis: str
    direction: str          # '+' (towards HI) or '-' (towards LO)
    mode: str
    nominal: float
    end: float
    boundary: Boundary      # in distance from the nominal value
    points: list            # [(value, survived, n)] in distance order, the nominal first

    def value(self, s: float) -> float:
        return self.nominal + (s if self.direction == '+' else -s)

    @property
    def estimate(self) -> float | None:
        return None if self.boundary.estimate is None else self.value(self.boundary.estimate)

    @property
    def interval(self) -> tuple[float, float]:
        """(low, high) in axis values (the order of the axis; infinite where open)."""
        a, b = self.value(self.boundary.low), self.value(self.boundary.high)
        return (a, b) if a <= b else (b, a)


def on_axis(st: ProbeStat, cfg: EnvelopeConfig, axis: str, direction: str) -> float | None:
    """Distance of a probe from the nominal value along ``axis`` in ``direction``, if it moves
    that axis alone to that side (0 for the nominal probe), else None."""
    if st.kind == 'sobol':
        return None
    s = None
    for a in cfg.axes:
        d = st.values[a.name] - a.nominal
        if a.name == axis:
            s = d if direction == '+' else -d
        elif d != 0:
            return None
    return s if s is not None and s >= 0 else None


def boundaries(cfg: EnvelopeConfig, stats) -> list[AxisBoundary]:
    out = []
    for s in cfg.searches():
        for mode in cfg.modes:
            pts = []
            for (_, m), st in stats.items():
                d = on_axis(st, cfg, s.axis, s.direction) if m == mode else None
                if d is not None:
                    pts.append((d, st))
            pts.sort(key=lambda p: p[0])
            b = boundary([Survival(d, st.survived, st.n) for d, st in pts])
            out.append(AxisBoundary(s.axis, s.direction, mode, s.start, s.end, b,
                                    [(st.values[s.axis], st.survived, st.n) for _, st in pts]))
    return out


def verdicts(bounds) -> dict[tuple, dict]:
    """(axis, direction) -> {rival: verdict, 'claim': combined} for PSMC against DSMC and NMPC."""
    by = {(b.axis, b.direction, b.mode): b for b in bounds}
    out = {}
    for (axis, direction, mode), b in by.items():
        if mode != CLAIMED:
            continue
        v = {r: compare(b.boundary, by[(axis, direction, r)].boundary) for r in RIVALS
             if (axis, direction, r) in by}
        if not v:
            continue
        vals = set(v.values())
        if vals == {'holds'}:
            claim = 'holds'
        elif 'does not hold' in vals:
            claim = 'does not hold'
        elif vals == {'not tested'}:
            claim = 'not tested'
        else:
            claim = 'inconclusive'
        out[(axis, direction)] = dict(v, claim=claim)
    return out


def slice_grid(cfg: EnvelopeConfig, stats, a: str, b: str, mode: str) -> dict:
    """Survival and median PRMSE over the slice (a, b) for one controller (rows: a, columns: b)."""
    va, vb = cfg.slice_values(a), cfg.slice_values(b)
    surv = np.full((len(va), len(vb)), math.nan)
    prmse = np.full_like(surv, math.nan)
    others = [x for x in cfg.axes if x.name not in (a, b)]
    for st in stats.values():
        if st.mode != mode or st.kind == 'sobol' or any(st.values[x.name] != x.nominal for x in others):
            continue
        if st.values[a] in va and st.values[b] in vb and st.n:
            i, j = va.index(st.values[a]), vb.index(st.values[b])
            surv[i, j], prmse[i, j] = st.frac, st.median_prmse
    return {'a': a, 'b': b, 'mode': mode, 'values_a': va, 'values_b': vb, 'survival': surv, 'median_prmse': prmse}


def sobol_indices(cfg: EnvelopeConfig, rows, mode: str) -> dict[str, Indices] | None:
    """{'failure': ..., 'prmse': ...} from the Sobol rows of ``mode`` (rows whose A, B or any
    AB_i run was a fault are left out); None without a Sobol sample."""
    if not cfg.sobol_m:
        return None
    d = len(cfg.axes)
    cells = defaultdict(dict)
    for r in rows:
        if r['mode'] != mode or not r['sobol']:
            continue
        label, j = r['sobol'].split('-')
        failed = cfg.failure.failed(r)
        if failed is not None:
            cap = cfg.failure.prmse_cap_cm
            cells[int(j)][label] = (float(failed), cap if failed else min(float(r['prmse_cm']), cap))
    labels = ['A', 'B'] + [f'AB{i}' for i in range(d)]
    full = [j for j in sorted(cells) if all(lab in cells[j] for lab in labels)]
    if len(full) < 2:
        return None
    out = {}
    for k, name in enumerate(('failure', 'prmse')):
        f = {lab: np.array([cells[j][lab][k] for j in full]) for lab in labels}
        out[name] = indices(f['A'], f['B'], [f[f'AB{i}'] for i in range(d)])
    return out

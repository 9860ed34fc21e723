"""An envelope's design: its configuration (``DIR/envelope.json``), its probes and which controller
flies each. No Dask, no ROS.

Three kinds of probe, all on one base scenario (the ``--scenario`` file with its ``--param``
edits):

- **one-factor**: one axis off its nominal value, found by bisection (``search.Search``) per
  controller and direction; the nominal probe (the scenario as given) is shared by all;
- **slices**: an ``n x n`` grid over two axes, the others nominal, every controller;
- **Sobol**: Saltelli's sample over all the axes at once (``sobol.saltelli``), every controller,
  one seed per sample row (the seeds taken in turn from ``--seeds``).

A probe is named by what it changes, ``<scenario>@<axis>=<value>[,<axis>=<value>]`` (values to six
digits, the nominal probe ``<scenario>@nominal``, a Sobol point ``<scenario>@sobol-<matrix>-<row>``),
so probes that coincide (a slice point on a one-factor probe) are flown once.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from quad_psmc.campaign.spec import CampaignError, apply_overrides, build_plan
from quad_psmc.envelope.axes import AXES, AxisError, AxisRange, apply_values, fmt_value
from quad_psmc.envelope.failure import FailureRule
from quad_psmc.envelope.search import Search
from quad_psmc.envelope.sobol import saltelli
from quad_psmc.io.config import ConfigError, read_yaml
from quad_psmc.io.scenario import load_scenario, scenario_path

#: bisection steps after the end probe (a search flies at most DEFAULT_DEPTH + 1 probes)
DEFAULT_DEPTH = 2
DEFAULT_SLICE_POINTS = 5
SOBOL_SEED = 0


@dataclass(frozen=True)
class Probe:
    values: tuple = ()           # ((axis, value), ...): the axes it moves off their nominal values
    tag: str = ''                # Sobol points: '<matrix>-<row>', e.g. 'AB2-0007'
    seeds: tuple | None = None   # None: the envelope's seeds

    def name(self, base: str) -> str:
        if self.tag:
            return f'{base}@sobol-{self.tag}'
        if not self.values:
            return f'{base}@nominal'
        return f"{base}@{','.join(f'{a}={fmt_value(v)}' for a, v in self.values)}"

    @property
    def kind(self) -> str:
        return 'sobol' if self.tag else ('nominal', 'axis', 'slice')[min(len(self.values), 2)]


@dataclass
class EnvelopeConfig:
    scenario: str                       # as given (a name or a path)
    base: str                           # the scenario's name (file stem)
    raw: dict                           # the base scenario's content, --param edits applied
    modes: tuple
    gain_set: str
    seeds: tuple
    axes: tuple                         # AxisRange
    depth: int = DEFAULT_DEPTH
    slices: tuple = ()                  # ((axis, axis), ...)
    slice_points: int = DEFAULT_SLICE_POINTS
    sobol_m: int = 0                    # Sobol base sample N = 2**sobol_m rows (0: none)
    failure: FailureRule = field(default_factory=FailureRule)
    params: dict = field(default_factory=dict)
    realism: str | None = None

    # -- the probes -------------------------------------------------------------------------------
    def axis(self, name: str) -> AxisRange:
        return next(a for a in self.axes if a.name == name)

    def probe(self, values: dict, tag: str = '', seeds=None) -> Probe:
        order = [a.name for a in self.axes]
        snapped = {a: AXES[a].snap(v) for a, v in values.items()}
        off = tuple((a, v) for a, v in sorted(snapped.items(), key=lambda kv: order.index(kv[0]))
                    if tag or v != self.axis(a).nominal)
        return Probe(off, tag, seeds)

    def searches(self) -> list[Search]:
        out = []
        for a in self.axes:
            for end in (a.lo, a.hi):
                if end != a.nominal:
                    out.append(Search(a.name, a.nominal, end, self.depth))
        return out

    def slice_probes(self) -> list[Probe]:
        out = []
        for a, b in self.slices:
            for va in self.slice_values(a):
                for vb in self.slice_values(b):
                    out.append(self.probe({a: va, b: vb}))
        return out

    def slice_values(self, name: str) -> list[float]:
        a = self.axis(name)
        return list(dict.fromkeys(a.axis.snap(v) for v in np.linspace(a.lo, a.hi, self.slice_points)))

    def sobol_points(self) -> list[tuple[str, int, Probe]]:
        """(matrix 'A' | 'B' | 'AB<i>', row, probe) of the Saltelli sample."""
        if not self.sobol_m:
            return []
        a, b, ab = saltelli(len(self.axes), self.sobol_m, SOBOL_SEED)
        lo = np.array([x.lo for x in self.axes])
        span = np.array([x.hi - x.lo for x in self.axes])
        out = []
        for label, mat in [('A', a), ('B', b)] + [(f'AB{i}', m) for i, m in enumerate(ab)]:
            for j, u in enumerate(mat):
                vals = {x.name: float(v) for x, v in zip(self.axes, lo + u * span)}
                seed = self.seeds[j % len(self.seeds)]
                out.append((label, j, self.probe(vals, f'{label}-{j:04d}', (seed,))))
        return out

    def fixed_probes(self) -> list[Probe]:
        """The probes every controller flies: nominal, slices, Sobol points (no duplicates)."""
        seen, out = set(), []
        for p in [self.probe({})] + self.slice_probes() + [p for _, _, p in self.sobol_points()]:
            if p.name(self.base) not in seen:
                seen.add(p.name(self.base))
                out.append(p)
        return out

    def flights(self, survival) -> dict[str, tuple[Probe, set]]:
        """probe name -> (probe, the modes that fly it), given ``survival(name, mode)`` (the observed
        survival fraction; None while not all seeds are recorded; NaN when all were faults)."""
        out = {p.name(self.base): (p, set(self.modes)) for p in self.fixed_probes()}
        for mode in self.modes:
            for s in self.searches():
                visited, nxt = s.walk(lambda v, s=s, mode=mode: survival(self.probe({s.axis: v}).name(self.base), mode))
                for v in visited + ([nxt] if nxt is not None else []):
                    p = self.probe({s.axis: v})
                    out.setdefault(p.name(self.base), (p, set()))[1].add(mode)
        return out

    def probe_scenario(self, probe: Probe) -> dict:
        return apply_values(self.raw, dict(probe.values))

    def max_runs(self) -> int:
        """Runs in the worst case: every search flies all its probes (a probe that coincides with
        another is flown once, so the true count can be lower)."""
        n = len(self.seeds)
        fixed = sum(len(p.seeds) if p.seeds else n for p in self.fixed_probes())
        return len(self.modes) * (fixed + n * sum(s.max_probes() for s in self.searches()))

    # -- envelope.json ----------------------------------------------------------------------------
    def as_dict(self) -> dict:
        return {'scenario': self.scenario, 'base': self.base, 'modes': list(self.modes), 'gain_set': self.gain_set,
                'seeds': list(self.seeds), 'axes': [a.as_dict() for a in self.axes], 'depth': self.depth,
                'slices': [list(s) for s in self.slices], 'slice_points': self.slice_points,
                'sobol_m': self.sobol_m, 'sobol_seed': SOBOL_SEED, 'failure': self.failure.as_dict(),
                'params': self.params, 'realism': self.realism, 'base_scenario': self.raw}

    def identity(self) -> dict:
        """What a resumed envelope must share with the recorded one."""
        d = self.as_dict()
        d['failure'] = {k: v for k, v in d['failure'].items() if k != 'definition'}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> EnvelopeConfig:
        axes = tuple(AxisRange(a['name'], a['lo'], a['hi'], a['nominal']) for a in d['axes'])
        return cls(d['scenario'], d['base'], d['base_scenario'], tuple(d['modes']), d['gain_set'], tuple(d['seeds']),
                   axes, d['depth'], tuple(tuple(s) for s in d['slices']), d['slice_points'], d['sobol_m'],
                   FailureRule.from_dict(d['failure']), d.get('params') or {}, d.get('realism'))


def base_scenario(name: str, params: dict) -> tuple[str, dict]:
    """(name, content) of the scenario ``name`` (a shipped name or a path) with the ``--param``
    edits applied, validated by the scenario schema (one-line ``AxisError`` otherwise)."""
    try:
        path = scenario_path(name)
        load_scenario(str(path))
        raw = read_yaml(path)
        edited, _ = apply_overrides(raw, params)
        with tempfile.TemporaryDirectory(prefix='quad_psmc-envelope-') as tmp:
            f = Path(tmp) / f'{path.stem}.yaml'
            f.write_text(yaml.safe_dump(edited, sort_keys=False))
            load_scenario(str(f))
    except (ConfigError, CampaignError) as exc:
        raise AxisError(str(exc)) from None
    if '@' in path.stem:
        raise AxisError(f"scenario name '{path.stem}': '@' is reserved for the envelope's probes")
    return path.stem, edited


def check_grid(name: str, raw: dict, modes, gain_set: str, seeds) -> None:
    """The campaign engine's own checks of modes, gain set and seeds, on the base scenario, before
    anything is written (one-line ``CampaignError``)."""
    with tempfile.TemporaryDirectory(prefix='quad_psmc-envelope-') as tmp:
        f = Path(tmp) / f'{name}.yaml'
        f.write_text(yaml.safe_dump(raw, sort_keys=False))
        build_plan([str(f)], list(modes), [gain_set], list(seeds))


def check_slices(slices, axes) -> tuple:
    names = {a.name for a in axes}
    out = []
    for a, b in slices:
        for x in (a, b):
            if x not in names:
                raise AxisError(f"--slice {a},{b}: '{x}' is not one of the envelope's axes ({', '.join(names)})")
        if a == b:
            raise AxisError(f'--slice {a},{b}: two different axes, please')
        out.append((a, b))
    return tuple(out)


__all__ = ['AXES', 'DEFAULT_DEPTH', 'EnvelopeConfig', 'Probe', 'base_scenario', 'check_slices']

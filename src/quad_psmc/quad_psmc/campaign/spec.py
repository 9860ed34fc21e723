"""A campaign's grid: which runs, with which scenario, gains and overrides. No Dask, no ROS.

Everything a run depends on is fixed here, in the client, before anything is sent to a worker:
the validated scenario (overrides applied, seed set), the controller's gains and the model
parameters. A run is then a pure function of (scenario, mode, gain set, seed, overrides, code).
"""
from __future__ import annotations

import copy
import json
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from quad_psmc.controllers import ModeUnavailable, controller_class
from quad_psmc.io.config import ConfigError, GAIN_SETS, gain_set, read_yaml, rescue_dsmc_gains
from quad_psmc.io.scenario import WIND_COUPLING_KEYS, load_scenario, scenario_path

#: sections whose presence switches a disturbance on: an override below them is applied only to
#: the scenarios that already have the section (it never adds gusts to a calm scenario)
OPTIONAL_SECTIONS = ('wind', 'uncertainty')
#: keys set by other options, never by --param
RESERVED = {'seed': '--seeds', 'controller.gain_set': '--gain-sets', 'realism': '--realism'}
MAX_SEED = 2**31 - 1


class CampaignError(ValueError):
    """A bad campaign argument (one line; the command exits 2)."""


# --- parsing -------------------------------------------------------------------------------------
def parse_seeds(text: str) -> list[int]:
    """``0-19,25`` -> [0, 1, ..., 19, 25] (sorted, unique)."""
    seeds: set[int] = set()
    for part in str(text).split(','):
        part = part.strip()
        m = re.fullmatch(r'(\d+)(?:-(\d+))?', part)
        if not m:
            raise CampaignError(f"malformed seed list '{text}': '{part}' is not N or N-M (e.g. 0-19,25)")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise CampaignError(f"malformed seed range '{part}': the end is below the start")
        if hi > MAX_SEED:
            raise CampaignError(f"seed {hi} out of range (0..{MAX_SEED})")
        if hi - lo > 1_000_000:
            raise CampaignError(f"seed range '{part}' is implausibly long")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def parse_names(text: str, what: str) -> list[str]:
    names = [n.strip() for n in str(text).split(',') if n.strip()]
    if not names:
        raise CampaignError(f'--{what}: empty list')
    return list(dict.fromkeys(names))


def parse_param(text: str) -> tuple[str, object]:
    """``wind.force_gain=0.1`` -> ('wind.force_gain', 0.1); the value is read as YAML."""
    key, sep, raw = str(text).partition('=')
    key = key.strip()
    if not sep or not re.fullmatch(r'[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*', key):
        raise CampaignError(f"--param '{text}': expected KEY=VALUE with a dotted scenario key, "
                            'e.g. wind.force_gain=0.1')
    if key in RESERVED:
        raise CampaignError(f"--param {key}: set by {RESERVED[key]}, not by --param")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError:
        raise CampaignError(f"--param {key}: value '{raw}' is not valid YAML") from None
    if value is None:
        raise CampaignError(f"--param {key}: missing value")
    return key, value


def overrides_text(overrides: dict) -> str:
    """Canonical one-cell form: ``duration=2.0;wind.force_gain=[0.1,0.1,0.1]`` (sorted keys)."""
    return ';'.join(f'{k}={json.dumps(v, separators=(",", ":"))}' for k, v in sorted(overrides.items()))


def apply_overrides(raw: dict, overrides: dict) -> tuple[dict, dict]:
    """(the raw scenario with ``overrides`` applied, the overrides that applied). A scalar given for
    a list-valued key (the wind coupling gains, any list already in the file) is broadcast."""
    out = copy.deepcopy(raw)
    applied = {}
    for key, value in overrides.items():
        parts = key.split('.')
        if parts[0] in OPTIONAL_SECTIONS and not isinstance(out.get(parts[0]), dict):
            continue
        node = out
        for p in parts[:-1]:
            if node.get(p) is None:
                node[p] = {}
            if not isinstance(node[p], dict):
                raise CampaignError(f"--param {key}: '{p}' is not a section of the scenario")
            node = node[p]
        old = node.get(parts[-1])
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if isinstance(old, list):
                value = [value] * len(old)
            elif parts[0] == 'wind' and parts[-1] in WIND_COUPLING_KEYS and len(parts) == 2:
                value = [value] * 3
        node[parts[-1]] = value
        applied[key] = value
    return out, applied


# --- the grid ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    scenario: str
    mode: str
    gain_set: str
    seed: int
    overrides: str = ''

    @property
    def key(self) -> tuple:
        return (self.scenario, self.mode, self.gain_set, int(self.seed))

    @property
    def run_id(self) -> str:
        return f'{self.scenario}-{self.mode}-{self.gain_set}-{self.seed}'


@dataclass
class ScenarioEntry:
    name: str
    raw: dict           # the file's content with the overrides applied
    resolved: dict      # load_scenario's validated form (seed: the file's)
    applied: dict       # the overrides that applied to it


@dataclass
class Plan:
    specs: list[RunSpec]
    scenarios: dict[str, ScenarioEntry]
    gain_sets: dict[str, str]                  # name in rows -> tuned | paper | path
    overrides: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def scenario_for(self, spec: RunSpec) -> dict:
        """The resolved scenario of one run (its seed set)."""
        return dict(self.scenarios[spec.scenario].resolved, seed=int(spec.seed))

    @staticmethod
    def rescue_gains() -> dict:
        """The controller node's rescue controller: DSMC, hand set (RESCUE_GAIN_SET), saturated."""
        return rescue_dsmc_gains()

    def gains_for(self, spec: RunSpec) -> dict:
        """The controller's gains as the controller node builds them: the gain set, then the
        scenario's ``controller.<mode>`` entries."""
        g = gain_set(self.gain_sets[spec.gain_set], spec.mode)
        ctrl = self.scenarios[spec.scenario].resolved.get('controller') or {}
        g.update(ctrl.get(spec.mode) or {})
        return g


def _load_with_overrides(name: str, overrides: dict, tmp: Path) -> ScenarioEntry:
    try:
        path = scenario_path(name)
        load_scenario(str(path))                      # the file itself is valid
        raw = read_yaml(path)
    except ConfigError as exc:
        raise CampaignError(str(exc)) from None
    stem = path.stem
    new, applied = apply_overrides(raw, overrides)
    f = tmp / f'{stem}.yaml'
    f.write_text(yaml.safe_dump(new, sort_keys=False))
    try:
        resolved = load_scenario(str(f))
    except ConfigError as exc:
        raise CampaignError(f'--param {overrides_text(applied)}: {exc}') from None
    return ScenarioEntry(stem, new, resolved, applied)


def _check_gain_set(name: str, modes) -> str:
    if name not in GAIN_SETS and not (name.endswith(('.yaml', '.yml')) and Path(name).is_file()):
        raise CampaignError(f"unknown gain set '{name}'; valid: {', '.join(GAIN_SETS)} or a .yaml path")
    try:
        for m in modes:
            gain_set(name, m)
    except ConfigError as exc:
        raise CampaignError(str(exc)) from None
    return Path(name).stem if name not in GAIN_SETS else name


def build_plan(scenarios, modes, gain_sets, seeds, overrides: dict | None = None) -> Plan:
    """Validate every argument and list the runs (scenario, mode, gain set, seed order)."""
    overrides = dict(overrides or {})
    for m in modes:
        try:
            controller_class(m)
        except ModeUnavailable as exc:
            raise CampaignError(str(exc)) from None
    gsets = {}
    for g in gain_sets:
        gsets[_check_gain_set(g, modes)] = g
    entries: dict[str, ScenarioEntry] = {}
    notes = []
    with tempfile.TemporaryDirectory(prefix='quad_psmc-campaign-') as tmp:
        for name in scenarios:
            e = _load_with_overrides(name, overrides, Path(tmp))
            if e.name in entries:
                raise CampaignError(f"two scenarios named '{e.name}'")
            entries[e.name] = e
    for key in overrides:
        skipped = [n for n, e in entries.items() if key not in e.applied]
        if skipped:
            notes.append(f"--param {key}: not applied to {', '.join(skipped)} (no '{key.split('.')[0]}' section)")
    specs = [RunSpec(s, m, g, seed, overrides_text(entries[s].applied))
             for s in entries for m in modes for g in gsets for seed in seeds]
    return Plan(specs, entries, gsets, overrides, notes)


def write_scenario_files(plan: Plan, folder: Path) -> dict[str, Path]:
    """One scenario file per scenario (overrides applied) for the graph engine's run_scenario.sh."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, e in plan.scenarios.items():
        f = folder / f'{name}.yaml'
        f.write_text(yaml.safe_dump(e.raw, sort_keys=False))
        out[name] = f
    return out


def merge_plans(plans) -> Plan | None:
    """One plan flying every run of ``plans`` (each built for its own scenario and overrides)."""
    merged = None
    for p in plans:
        if merged is None:
            merged = p
        else:
            merged.specs += p.specs
            merged.scenarios.update(p.scenarios)
            merged.gain_sets.update(p.gain_sets)
            merged.notes += p.notes
    return merged

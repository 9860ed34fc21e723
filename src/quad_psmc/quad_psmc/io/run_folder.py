"""A run folder as run_scenario.sh leaves it (``DIR/bag``, ``DIR/scenario.yaml``,
``DIR/params/*.yaml``): where its bag is, its name, and the scenario and controller settings it
was flown with. Any bag path works: a bag directory, its storage file, or the run folder."""
from __future__ import annotations

from pathlib import Path

import yaml

from quad_psmc.io.bag_files import load_yaml
from quad_psmc.io.realism import realism_meta


def bag_dir(bag: Path) -> Path:
    """The rosbag2 directory of ``bag`` (a bag directory, its storage file, or a run folder)."""
    bag = Path(bag)
    if bag.is_file():
        return bag.parent
    if bag.is_dir() and not (bag / 'metadata.yaml').exists() and (bag / 'bag').is_dir():
        return bag / 'bag'
    return bag


def run_dir(bag: Path) -> Path:
    """The run folder (run_scenario.sh's DIR) that holds the bag directory."""
    return bag_dir(bag).parent


def run_name(bag) -> str:
    d = bag_dir(Path(bag))
    return d.parent.name if d.name == 'bag' and d.parent.name else d.name


def _read_yaml(f: Path):
    try:
        return load_yaml(f.read_text()) if f.is_file() else None
    except (OSError, yaml.YAMLError):
        return None


def run_scenario(bag) -> dict | None:
    """The resolved scenario (``scenario.yaml`` beside the bag), or None."""
    s = _read_yaml(run_dir(bag) / 'scenario.yaml')
    return s if isinstance(s, dict) else None


def controller_params(bag) -> dict:
    """The controller node's parameters of the run (``params/controller.yaml``), flat, or {}."""
    p = _read_yaml(run_dir(bag) / 'params' / 'controller.yaml')
    if not isinstance(p, dict):
        return {}
    for v in p.values():
        if isinstance(v, dict) and isinstance(v.get('ros__parameters'), dict):
            return v['ros__parameters']
    return {}


def run_metadata(bag: Path) -> dict:
    """Scenario, mode, seed, gain set and variant from the run folder (written by
    run_scenario.sh); keys it cannot find are left out."""
    out = {}
    s = run_scenario(bag)
    if s is not None:
        out = {'scenario': s.get('name'), 'mode': s.get('mode'), 'seed': s.get('seed')}
    params = controller_params(bag)
    ctrl = (s or {}).get('controller') or {}
    if params.get('mode') and not out.get('mode'):
        out['mode'] = params['mode']
    gain = params.get('gain_set') or ctrl.get('gain_set')
    if gain is None and (params or s is not None):
        gain = 'tuned'   # the controller's default
    if gain is not None:
        out['gain_set'] = Path(str(gain)).stem if str(gain).endswith(('.yaml', '.yml')) else str(gain)
    sat = params.get('dsmc.saturate', (ctrl.get('dsmc') or {}).get('saturate'))
    if sat is not None:
        out['saturate'] = bool(sat)
    realism = (s or {}).get('realism')
    if isinstance(realism, dict):          # flown under a realism profile (docs/realism.md)
        out.update(realism_meta(realism))
    return {k: v for k, v in out.items() if v is not None}


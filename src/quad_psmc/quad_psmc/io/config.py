"""Finding and reading the project's YAML files (ROS 2 parameter files and scenarios). No ROS.

The files live in the workspace's top-level ``config/`` and are installed to
``share/quad_psmc/config``. Lookup order: ``$QUAD_PSMC_CONFIG_DIR``, the installed share
directory (via AMENT_PREFIX_PATH), then the source tree next to this package.
"""
from __future__ import annotations

import copy
import os
from pathlib import Path

import yaml

from quad_psmc.controllers import FALLBACK_DSMC_MODES
from quad_psmc.controllers.defaults import GAIN_DEFAULTS
from quad_psmc.core.model import QuadParams

#: the sampler seeds of the tuning studies: each seed's best sets are the gain set ``tuned-sS``
TUNING_SEEDS = (0, 1, 2, 3, 4)
#: the effort-weight sensitivity sets: seed 0's best sets of every mode tuned with the effort weight
#: at 0 and at 30 (the default is 10; tuning.objective.EFFORT_WEIGHTS), written once all five exist
EFFORT_WEIGHT_SETS = {0.0: 'tuned-w0', 30.0: 'tuned-w30'}
GAIN_SETS = ('tuned', 'paper', 'hand') + tuple(f'tuned-s{s}' for s in TUNING_SEEDS) + tuple(EFFORT_WEIGHT_SETS.values())


class ConfigError(ValueError):
    """A bad or missing configuration file or key (one-line message)."""


def config_dir() -> Path:
    env = os.environ.get('QUAD_PSMC_CONFIG_DIR')
    if env:
        return Path(env)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        cand = Path(prefix) / 'share' / 'quad_psmc' / 'config'
        if prefix and (cand / 'quadrotor.yaml').is_file():
            return cand
    src = Path(__file__).resolve().parents[3] / 'config'
    if (src / 'quadrotor.yaml').is_file():
        return src
    raise ConfigError('cannot find the quad_psmc config directory; set QUAD_PSMC_CONFIG_DIR')


#: file text -> its parsed mapping: parsing is what costs (a controller node reads the same gain
#: files once per mode), and keyed by the text itself a changed file is never served stale
_PARSED: dict[str, dict] = {}


def read_yaml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f'{path}: file not found')
    text = path.read_text()
    data = _PARSED.get(text)
    if data is None:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            where = f' (line {mark.line + 1})' if mark else ''
            raise ConfigError(f'{path}: not valid YAML{where}') from None
        if not isinstance(data, dict):
            raise ConfigError(f'{path}: expected a mapping at the top level')
        if len(_PARSED) < 256:
            _PARSED[text] = data
    return copy.deepcopy(data)


def _flatten(d: dict, prefix: str = '') -> dict:
    out = {}
    for k, v in d.items():
        key = f'{prefix}{k}'
        if isinstance(v, dict):
            out.update(_flatten(v, key + '.'))
        else:
            out[key] = v
    return out


def load_params_file(path, node: str = '/**') -> dict:
    """Flattened ``ros__parameters`` of a ROS 2 parameters file (wildcard and node entries)."""
    data = read_yaml(path)
    flat = {}
    for name, entry in data.items():
        if name in ('/**', node, node.lstrip('/')) and isinstance(entry, dict):
            params = entry.get('ros__parameters')
            if not isinstance(params, dict):
                raise ConfigError(f"{path}: entry '{name}' has no 'ros__parameters' mapping")
            flat.update(_flatten(params))
    return flat


def quad_params(flat: dict | None = None) -> QuadParams:
    """Table 1 from ``quad.*`` keys (default: config/quadrotor.yaml)."""
    if flat is None:
        flat = load_params_file(config_dir() / 'quadrotor.yaml')
    values = {k[len('quad.'):]: v for k, v in flat.items() if k.startswith('quad.')}
    try:
        return QuadParams.from_dict(values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(str(exc)) from None


def gain_set(name: str, mode: str) -> dict:
    """The whole gain dict law ``mode`` is built with from gain set ``name`` ('tuned', 'paper',
    'hand', 'tuned-s0' ... 'tuned-s4' or a path to a YAML file): its ``mode.*`` section, and for the
    MPC laws the DSMC gains of their last fallback (``fallback_dsmc``, the rescue's set)."""
    if name in GAIN_SETS:
        path = config_dir() / 'controllers' / f'{name}.yaml'
        weight = next((w for w, g in EFFORT_WEIGHT_SETS.items() if g == name), None)
        if weight is not None and not path.is_file():
            raise ConfigError(f"gain set '{name}' is not generated yet: run `tune MODE --seed 0 --effort-weight "
                              f"{weight:g}` for every mode ({path})")
    elif name.endswith(('.yaml', '.yml')):
        path = Path(name)
    else:
        raise ConfigError(f"unknown gain_set '{name}'; valid: {', '.join(GAIN_SETS)} or a .yaml path")
    flat = load_params_file(path)
    prefix = mode + '.'
    # the law's declared defaults first: a set may leave its solver options out
    gains = {**GAIN_DEFAULTS.get(mode, {}), **{k[len(prefix):]: v for k, v in flat.items() if k.startswith(prefix)}}
    if mode in FALLBACK_DSMC_MODES:   # the MPC laws' last fallback: a saturated DSMC with these gains
        gains['fallback_dsmc'] = gain_set(RESCUE_GAIN_SET, 'dsmc')
    return gains


#: the gain set whose saturated DSMC is the controller node's rescue and the MPC laws' last fallback:
#: the hand-tuned values, fixed (regenerating ``tuned`` with the tuner must not change the rescue)
RESCUE_GAIN_SET = 'hand'


def rescue_dsmc_gains() -> dict:
    """The rescue controller's gains: the hand set's DSMC, saturated to eq. 28."""
    return {**gain_set(RESCUE_GAIN_SET, 'dsmc'), 'saturate': True}

"""Realism profiles (config/realism/*.yaml, docs/realism.md): finding, reading and checking them. No ROS.

A profile is named (``ideal``, ``realistic``: the files in config/realism/), a path to a YAML file,
or a mapping of values (a scenario's ``realism:``); a mapping may start from a named profile with
``base: NAME`` and change some of its values. The result is the plain-data form of
``core.realism.RealismProfile`` that a resolved scenario carries.
"""
from __future__ import annotations

import copy
from pathlib import Path

from quad_psmc.core.realism import RealismProfile
from quad_psmc.io.config import ConfigError, config_dir, read_yaml


def profile_names() -> list[str]:
    """The shipped profiles (the files in config/realism/), sorted."""
    return sorted(f.stem for f in (config_dir() / 'realism').glob('*.yaml'))


def _profile_file(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return p
    cand = config_dir() / 'realism' / f'{name_or_path}.yaml'
    if not cand.is_file():
        raise ConfigError(f"unknown realism profile '{name_or_path}'; available: {', '.join(profile_names())} "
                          '(or a .yaml path)')
    return cand


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve_realism(spec, where: str = 'realism') -> dict:
    """The resolved profile (``RealismProfile.as_dict``) of a name, a path or a mapping of values."""
    if isinstance(spec, str):
        path = _profile_file(spec)
        values, name = read_yaml(path), path.stem
    elif isinstance(spec, dict):
        values = dict(spec)
        base = values.pop('base', None)
        name = values.pop('name', None)
        if base is not None:
            if not isinstance(base, str):
                raise ConfigError(f'{where}.base: expected a profile name, got {base!r}')
            path = _profile_file(base)
            values = _merge(read_yaml(path), values)
            name = name or f'{path.stem}+'
        name = name or 'custom'
    else:
        raise ConfigError(f'{where}: expected a profile name or a mapping of values, got {spec!r}')
    try:
        return RealismProfile.from_dict(values, name=str(name)).as_dict()
    except ValueError as exc:
        raise ConfigError(f'{where}: {exc}') from None


def load_profile(spec) -> RealismProfile:
    """The profile object of a name, a path, a mapping or an already resolved profile."""
    return RealismProfile.from_dict(resolve_realism(spec) if not isinstance(spec, RealismProfile) else spec.as_dict())


def node_parameters(profile: dict) -> dict:
    """A resolved profile as the plant's and the estimator's ROS parameters (flat, ``actuators.*``,
    ``sensors.*``, ``estimator.*``; ``ros.realism_params`` declares and reads them back). A slew
    without limit is 0.0 there (ROS parameter files have no infinity)."""
    act = profile['actuators']
    out = {'actuators.motor_tau_s': float(act['motor_tau_s']),
           'actuators.motor_slew_rps2': float(act['motor_slew_rps2'] or 0.0),
           'actuators.cmd_delay_steps': int(act['cmd_delay_steps'])}
    sensors = profile.get('sensors')
    out['sensors.enabled'] = sensors is not None
    for channel, noise in (sensors or {}).items():
        if isinstance(noise, dict):
            out.update({f'sensors.{channel}.{k}': float(v) for k, v in noise.items()})
    if sensors is not None:
        out['sensors.latency_steps'] = int(sensors['latency_steps'])
    for k, v in (profile.get('estimator') or {}).items():
        out[f'estimator.{k}'] = float(v)
    return out


def seeded(profile: dict | None) -> bool:
    """Whether a resolved profile draws from the run's seed (its sensors add noise or bias): then
    every seed of a scenario is a different run, even of a scenario without gusts."""
    sensors = (profile or {}).get('sensors') or {}
    return any(v for c in sensors.values() if isinstance(c, dict) for v in c.values())


def realism_meta(profile: dict) -> dict:
    """A run's metadata of its realism profile: its name, and ``realism_seeded`` when its sensors
    draw from the seed (:func:`seeded`)."""
    return {'realism': profile.get('name'), **({'realism_seeded': True} if seeded(profile) else {})}

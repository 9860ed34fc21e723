"""``--realism NAME``: a realism profile (docs/realism.md: rotor lag, command delay, sensors and an
EKF) on the base scenario, so on every probe. The scenario key ``realism:`` takes the name; the
realism axes (``cmd_delay``, ``motor_tau``, ``sensor_noise``) then move that profile's values.
"""
from __future__ import annotations

import copy

from quad_psmc.envelope.axes import AxisError
from quad_psmc.io.config import ConfigError
from quad_psmc.io.realism import resolve_realism


def apply_realism(raw: dict, name: str) -> dict:
    """A copy of the scenario ``raw`` flown under the realism profile ``name`` (a name in
    config/realism/ or a .yaml path); one-line ``AxisError`` for an unknown profile."""
    try:
        resolve_realism(name, '--realism')
    except ConfigError as exc:
        raise AxisError(str(exc)) from None
    out = copy.deepcopy(raw)
    out['realism'] = name
    return out

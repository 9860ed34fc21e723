"""``--realism NAME``: a realism profile (actuator lag, command delay, sensor noise) on every probe.

The profiles live in ``config/realism/NAME.yaml``; this checkout has none yet, so the option
refuses with a one-line error naming what is missing.
"""
from __future__ import annotations

from quad_psmc.envelope.axes import AxisError
from quad_psmc.io.config import config_dir


def realism_names() -> list[str]:
    d = config_dir() / 'realism'
    return sorted(f.stem for f in d.glob('*.yaml')) if d.is_dir() else []


def apply_realism(raw: dict, name: str) -> dict:
    """The scenario ``raw`` flown under the realism profile ``name``."""
    names = realism_names()
    if not names:
        raise AxisError(f"--realism {name}: this checkout has no realism profiles ({config_dir() / 'realism'} "
                        'does not exist)')
    raise AxisError(f"--realism {name}: unknown profile; available: {', '.join(names)}")

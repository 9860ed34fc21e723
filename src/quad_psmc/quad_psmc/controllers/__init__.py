"""Controller registry: mode name -> class. A new controller is one new file plus one line here."""
from __future__ import annotations

import importlib

#: mode -> (module, class name)
MODES = {
    'dsmc': ('quad_psmc.controllers.dsmc', 'DSMC'),
    'nmpc': ('quad_psmc.controllers.nmpc', 'NMPC'),
    'psmc': ('quad_psmc.controllers.psmc', 'PSMC'),
    'smc': ('quad_psmc.controllers.smc', 'SMC'),
    'ibc': ('quad_psmc.controllers.ibc', 'IBC'),
}


#: the laws whose last fallback is a saturated DSMC: they take its gains as ``fallback_dsmc``
FALLBACK_DSMC_MODES = ('nmpc', 'psmc')


class ModeUnavailable(ValueError):
    pass


def check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ModeUnavailable(f"unknown mode '{mode}'; valid modes: {', '.join(MODES)}")


def controller_class(mode: str):
    """The class for ``mode``; one-line ModeUnavailable if unknown or not importable here."""
    check_mode(mode)
    module, name = MODES[mode]
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ModeUnavailable(f"mode '{mode}' is not available in this build ({exc})") from None


def make_controller(mode: str, params, dt: float, gains: dict):
    """The law ``mode`` built with its whole gain dict ``gains``."""
    return controller_class(mode)(params, dt, gains)


def rescue_law(params, dt: float, dsmc_gains: dict):
    """The law that flies a state outside an optimiser's domain, and an MPC's last fallback: DSMC
    with ``dsmc_gains``, its command saturated to eq. 28. The one place it is built."""
    return make_controller('dsmc', params, dt, {**dsmc_gains, 'saturate': True})

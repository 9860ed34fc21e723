"""The never-without-a-command chain (docs/mpc.md, "Fallback chain"): when a solve fails, the last
good plan's input at the current time; when there is none or it ran out, saturated DSMC."""
from __future__ import annotations

import math

from quad_psmc.core.model import QuadParams
from quad_psmc.core.reference import Preview
from quad_psmc.controllers import rescue_law


def shifted_input(plan, k: int, dt: float, h: float, N: int):
    """u of ``plan = (k_plan, X, U)`` at step ``k`` (``U[1]`` one step later when h == dt), or None
    if there is no plan or it ran out."""
    if plan is None:
        return None
    k_plan, _, U = plan
    j = int(math.floor((k - k_plan) * dt / h + 1e-9))
    return U[j] if j < N else None


class FallbackChain:
    """Shifted plan, then saturated DSMC built from ``dsmc_gains`` (the caller's DSMC gain dict;
    ``saturate`` is forced on). The DSMC is reset whenever it takes over, so its desired-angle rate
    filter never sees stale angles."""

    def __init__(self, params: QuadParams, dt: float, h: float, N: int, dsmc_gains: dict | None):
        self.dt, self.h, self.N = dt, h, N
        if dsmc_gains is None:
            raise ValueError("gain 'fallback_dsmc' missing: the DSMC gains of the last fallback "
                             "(io.config.gain_set adds the rescue set's)")
        self.dsmc = rescue_law(params, dt, dsmc_gains)
        self.dsmc_active = False

    def reset(self) -> None:
        self.dsmc_active = False
        self.dsmc.reset()

    def solved(self) -> None:
        """A good solve: the next DSMC takeover starts afresh."""
        self.dsmc_active = False

    def command(self, plan, k: int, x0, ref: Preview):
        """(u, 'shifted' | 'dsmc') for step ``k``; ``x0`` is the angle-canonical state."""
        u = shifted_input(plan, k, self.dt, self.h, self.N)
        if u is not None:
            self.dsmc_active = False
            return u, 'shifted'
        if not self.dsmc_active:
            self.dsmc.reset()
        self.dsmc_active = True
        return self.dsmc.compute(x0, ref).u, 'dsmc'

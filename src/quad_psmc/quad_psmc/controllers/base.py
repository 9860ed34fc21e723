"""The one small interface every controller implements (a new controller is one new file)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_psmc.controllers.gains import check_gain_keys
from quad_psmc.core.model import QuadParams
from quad_psmc.core.reference import Preview  # noqa: F401 - the type every compute() takes


@dataclass
class ControlOutput:
    """What one control step produces."""

    u: np.ndarray                    # [T, tau_x, tau_y, tau_z] commanded
    attitude_ref: np.ndarray         # [phi_d, theta_d, psi_d] (rad)
    info: dict = field(default_factory=dict)  # solver status, fallback flags, ...


class Controller:
    """What a control law is: the template every law implements (a new law is one new file).

    Attributes a law may set (the defaults suit a law that needs only this step's reference):

    name : str
        The mode name (``controllers.MODES``).
    horizon : int
        Preview rows the law needs beyond row 0 (0: this step's reference only).
    preview_step : float or None
        Spacing (s) of the preview rows; None: the control period ``dt``.
    needs_domain : bool
        An optimisation-based law is only handed states inside ``core.step.DomainLimits``; beyond
        them the rescue law flies (``core.step.ControlStep``).
    gain_keys : tuple of str
        Every gain the law takes. Its constructor refuses a dict with a key missing or unknown
        (one-line ``ValueError``): the caller passes the whole gain set.
    gain_defaults : dict
        The value a gain set that leaves a key out gets (``io.config.gain_set`` completes sets from
        it); empty for laws whose gains must all be given. Its keys join ``gain_keys``.

    Methods: ``compute(x, ref)`` the command for the paper state ``x`` (docs/model.md §1) at step
    k and a ``Preview`` whose row 0 is step k; ``reset()`` forgets internal state (filters, warm
    starts); ``warmup()`` prepares expensive resources (a compiled solver) before the first step.
    """

    name = 'base'
    horizon = 1
    preview_step: float | None = None
    needs_domain = False
    gain_keys: tuple = ()
    gain_defaults: dict = {}

    def __init__(self, params: QuadParams, dt: float = 0.01, gains: dict | None = None):
        self.p = params
        self.dt = dt
        keys = tuple(self.gain_keys) + tuple(k for k in self.gain_defaults if k not in self.gain_keys)
        self.gains = check_gain_keys(self.name, gains or {}, keys)

    def reset(self) -> None:
        """Forget internal state (filters, warm starts)."""

    def warmup(self) -> None:
        """Build what the first step would otherwise wait for (nothing for most laws)."""

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        raise NotImplementedError


def thrust_and_attitude(V, psi: float, m: float, max_tilt: float):
    """Thrust and desired roll/pitch from the wanted ``V = R e_z T/m`` (eqs. 17-19, docs/model.md §4).

    ``V[2]`` is floored at 1e-3 (never a downward thrust) and the tilt limited to ``max_tilt``
    (rad); then ``T = m |V|``, ``phi_d = asin((V1 s_psi - V2 c_psi) m/T)``,
    ``theta_d = atan2(V1 c_psi + V2 s_psi, V3)`` with the measured yaw ``psi``.
    """
    V = np.array(V, dtype=float)
    V[2] = max(V[2], 1e-3)
    horiz = math.hypot(V[0], V[1])
    max_h = V[2] * math.tan(max_tilt)
    if horiz > max_h:
        V[0] *= max_h / horiz
        V[1] *= max_h / horiz
    T = m * float(np.linalg.norm(V))
    cps, sps = math.cos(psi), math.sin(psi)
    phi_d = math.asin(max(-1.0, min(1.0, (V[0] * sps - V[1] * cps) * m / T)))
    theta_d = math.atan2(V[0] * cps + V[1] * sps, V[2])
    return T, phi_d, theta_d


class FilteredDifference:
    """Rate of a sampled signal: backward difference through a first-order low-pass (time constant tau)."""

    def __init__(self, dt: float, tau: float, n: int):
        self.dt, self.alpha, self.n = dt, dt / (tau + dt), n
        self.reset()

    def reset(self) -> None:
        self._prev = None
        self.rate = np.zeros(self.n)

    def update(self, value) -> np.ndarray:
        value = np.asarray(value, dtype=float)
        if self._prev is not None:
            self.rate = self.rate + self.alpha * ((value - self._prev) / self.dt - self.rate)
        self._prev = value
        return self.rate

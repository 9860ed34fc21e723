"""The one small interface every controller implements (a new controller is one new file)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_psmc.core.model import QuadParams
from quad_psmc.core.reference import Preview  # noqa: F401 - the type every compute() takes


@dataclass
class ControlOutput:
    """What one control step produces."""

    u: np.ndarray                    # [T, tau_x, tau_y, tau_z] commanded
    attitude_ref: np.ndarray         # [phi_d, theta_d, psi_d] (rad)
    info: dict = field(default_factory=dict)  # solver status, fallback flags, ...


class Controller:
    """Base class. Subclasses set ``name`` and implement ``compute``.

    ``compute(x, ref)`` takes the paper state (docs/model.md §1) at step k and a ``Preview`` whose row 0
    is step k, and returns the command for step k. ``horizon`` says how many preview rows
    beyond row 0 the controller needs.
    """

    name = 'base'
    horizon = 1
    #: an optimisation-based law only ever sees states inside ``core.step.DomainLimits``
    needs_domain = False

    def __init__(self, params: QuadParams, dt: float = 0.01):
        self.p = params
        self.dt = dt

    def reset(self) -> None:
        """Forget internal state (filters, warm starts)."""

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

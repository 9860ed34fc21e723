"""The one small interface every controller implements (a new controller is one new file)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import QuadParams


@dataclass
class Preview:
    """Reference over a horizon: row 0 is the current step k, row j is step k + j.

    ``pos, vel, acc`` are (n, 3) world-frame arrays; ``yaw, yaw_rate`` are (n,).
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def is_finite(self) -> bool:
        return all(np.all(np.isfinite(a)) for a in (self.t, self.pos, self.vel, self.acc, self.yaw, self.yaw_rate))


@dataclass
class ControlOutput:
    """What one control step produces."""

    u: np.ndarray                    # [T, tau_x, tau_y, tau_z] commanded
    attitude_ref: np.ndarray         # [phi_d, theta_d, psi_d] (rad)
    info: dict = field(default_factory=dict)  # solver status, fallback flags, ...


class Controller:
    """Base class. Subclasses set ``name`` and implement ``compute``.

    ``compute(x, ref)`` takes the paper state (SPEC 1) at step k and a ``Preview`` whose row 0
    is step k, and returns the command for step k. ``horizon`` says how many preview rows
    beyond row 0 the controller needs.
    """

    name = 'base'
    horizon = 1

    def __init__(self, params: QuadParams, dt: float = 0.01):
        self.p = params
        self.dt = dt

    def reset(self) -> None:
        """Forget internal state (filters, warm starts)."""

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        raise NotImplementedError

"""Actuators between the controller's command and the rigid body (docs/realism.md). No ROS.

The paper's plant is ideal: the rotors produce the commanded wrench (within their speed limits)
the instant it is commanded. Real rotors have a speed time constant of tens of milliseconds, and
a command computed from the sample at t_k reaches the motors some time later. This module adds,
per control period ``dt`` and in this order:

1. a transport delay of ``cmd_delay_steps`` whole periods: the mixer gets the command of step
   k - N at step k (the N steps before the first command hold the hover command);
2. the rotor mixer (docs/model.md §2): the wanted squared speeds ``M^-1 u``, clipped to the motors'
   range, are each rotor's speed command;
3. a first-order lag of each rotor's speed towards its command, ``dw/dt = (w_c - w) / motor_tau_s``,
   solved exactly over the period (zero-order hold of the command), and a slew limit
   ``|dw/dt| <= motor_slew_rps2``;
4. the wrench the rotors produce on average over the period, ``M mean(w^2)``, which the truth
   model holds over the period (its RK4 substeps).

Every default is the paper's ideal (no delay, no lag, no slew limit): then ``step`` is exactly the
ideal mixer's ``RotorMixer.apply``, bit for bit.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from quad_psmc.core.model import QuadParams, RotorMixer


@dataclass(frozen=True)
class ActuatorParams:
    """The actuator model's parameters.

    Parameters
    ----------
    motor_tau_s : float
        First-order time constant of each rotor's speed, s (0: the speed follows its command at once).
    motor_slew_rps2 : float
        Largest rate of change of a rotor's speed, rad/s^2 (``math.inf``: no limit).
    cmd_delay_steps : int
        Whole control periods between a command and the mixer (0: the command of step k acts in
        period k).
    """

    motor_tau_s: float = 0.0
    motor_slew_rps2: float = math.inf
    cmd_delay_steps: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.motor_tau_s) and self.motor_tau_s >= 0.0):
            raise ValueError(f'actuators.motor_tau_s must be a finite number >= 0 s, got {self.motor_tau_s}')
        if not self.motor_slew_rps2 > 0.0:
            raise ValueError(f'actuators.motor_slew_rps2 must be > 0 rad/s^2 (or none), got {self.motor_slew_rps2}')
        if isinstance(self.cmd_delay_steps, bool) or int(self.cmd_delay_steps) != self.cmd_delay_steps \
                or not 0 <= self.cmd_delay_steps <= 100:
            raise ValueError(f'actuators.cmd_delay_steps must be a whole number of steps in [0, 100], '
                             f'got {self.cmd_delay_steps}')

    @property
    def rotor_dynamics(self) -> bool:
        """Whether the rotors' speed has dynamics (a lag or a slew limit)."""
        return self.motor_tau_s > 0.0 or math.isfinite(self.motor_slew_rps2)

    @property
    def ideal(self) -> bool:
        """The paper's actuators: no delay, no rotor dynamics."""
        return not self.rotor_dynamics and self.cmd_delay_steps == 0

    def as_dict(self) -> dict:
        return {'motor_tau_s': self.motor_tau_s,
                'motor_slew_rps2': None if math.isinf(self.motor_slew_rps2) else self.motor_slew_rps2,
                'cmd_delay_steps': int(self.cmd_delay_steps)}

    @classmethod
    def from_dict(cls, values: dict | None) -> ActuatorParams:
        """From a profile's ``actuators`` mapping; ``motor_slew_rps2: null`` is no limit."""
        values = dict(values or {})
        unknown = sorted(set(values) - {'motor_tau_s', 'motor_slew_rps2', 'cmd_delay_steps'})
        if unknown:
            raise ValueError(f"actuators: unknown key '{unknown[0]}'; allowed: cmd_delay_steps, motor_slew_rps2, "
                             'motor_tau_s')
        slew = values.get('motor_slew_rps2')
        return cls(motor_tau_s=_number('actuators.motor_tau_s', values.get('motor_tau_s', 0.0)),
                   motor_slew_rps2=math.inf if slew is None else _number('actuators.motor_slew_rps2', slew),
                   cmd_delay_steps=_whole('actuators.cmd_delay_steps', values.get('cmd_delay_steps', 0)))


def _number(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f'{name}: expected a number, got {v!r}')
    return float(v)


def _whole(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v:
        raise ValueError(f'{name}: expected a whole number, got {v!r}')
    return int(v)


class ActuatorModel:
    """Template of an actuator model: the command of each step in, the wrench the rotors apply over
    that step's period out. Subclasses implement ``step``; ``reset`` puts the model at hover.

    ``step(u_cmd, du=None) -> applied``: ``u_cmd`` = [T (N), tau_x, tau_y, tau_z (N m)] commanded at
    this step; ``du`` an input disturbance of the same units added to the command that reaches the
    mixer (case 3, docs/model.md §6); ``applied`` the wrench held over the period, same units.
    """

    def step(self, u_cmd, du=None) -> np.ndarray:
        raise NotImplementedError

    def reset(self) -> None:
        raise NotImplementedError


class RotorActuators(ActuatorModel):
    """Delay, mixer, first-order rotor lag and slew limit (the module docstring), per period ``dt`` (s).

    ``speeds``: the rotors' speeds at the end of the last period (rad/s); at start, hover speeds."""

    def __init__(self, quad: QuadParams, dt: float, params: ActuatorParams | None = None):
        self.quad, self.dt = quad, float(dt)
        self.params = params or ActuatorParams()
        self.mixer = RotorMixer(quad)
        self.hover = np.array([quad.hover_thrust, 0.0, 0.0, 0.0])
        p = self.params
        self.decay = math.exp(-self.dt / p.motor_tau_s) if p.motor_tau_s > 0 else 0.0
        self.max_change = p.motor_slew_rps2 * self.dt
        self.reset()

    def reset(self) -> None:
        self.queue = deque(self.hover.copy() for _ in range(int(self.params.cmd_delay_steps)))
        self.speeds = self.mixer.rotor_speeds(self.hover)

    def delayed(self, u_cmd) -> np.ndarray:
        """The command that reaches the mixer this step (``u_cmd`` itself without a delay)."""
        u = np.asarray(u_cmd, dtype=float)
        if not self.queue:
            return u
        self.queue.append(u)
        return self.queue.popleft()

    def step(self, u_cmd, du=None) -> np.ndarray:
        u = self.delayed(u_cmd)
        if du is not None:
            u = u + np.asarray(du, dtype=float)
        if not self.params.rotor_dynamics:
            return self.mixer.apply(u)
        if not np.all(np.isfinite(u)):
            raise ValueError(f'non-finite command {u.tolist()}')
        target = self.mixer.rotor_speeds(u)
        w0 = self.speeds
        w1, mean_sq = self.rotor_response(w0, target)
        self.speeds = w1
        return self.mixer.M @ mean_sq

    def rotor_response(self, w0: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(speeds at the end of the period, mean squared speeds over it) from speeds ``w0`` under
        the held speed command ``target`` (rad/s).

        Without a binding slew limit the lag is solved exactly: ``w(t) = c + d e^(-t/tau)`` with
        ``c = target``, ``d = w0 - target``, whose mean of ``w^2`` over the period is
        ``c^2 + 2 c d (tau/dt)(1 - a) + d^2 (tau/(2 dt))(1 - a^2)``, ``a = e^(-dt/tau)``. Where the
        slew limit binds, the speed ramps at the limit for the whole period."""
        tau, dt, a = self.params.motor_tau_s, self.dt, self.decay
        d = w0 - target
        w1 = target + d * a
        if tau > 0:
            mean_sq = target**2 + 2 * target * d * (tau / dt) * (1 - a) + d**2 * (tau / (2 * dt)) * (1 - a * a)
        else:
            mean_sq = target**2
        change = w1 - w0
        limited = np.abs(change) > self.max_change
        if np.any(limited):
            ramp = np.sign(change) * self.max_change
            w1 = np.where(limited, w0 + ramp, w1)
            r = ramp / dt
            mean_sq = np.where(limited, w0**2 + w0 * r * dt + r**2 * dt**2 / 3.0, mean_sq)
        return w1, mean_sq


def make_actuators(quad: QuadParams, dt: float, params: ActuatorParams | None) -> RotorActuators | None:
    """The actuator model of ``params``, or None for the paper's ideal actuators (the plant's
    own mixer then, unchanged)."""
    if params is None or params.ideal:
        return None
    return RotorActuators(quad, dt, params)

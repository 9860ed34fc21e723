"""What a motion-capture system and a gyro report of the true state (docs/realism.md). No ROS.

Four channels, each in the frame of the contract's truth topics (docs/graph.md): the position (m,
world) and the ZYX Euler angles (rad) of the motion-capture pose, the world velocity (m/s) the
motion-capture system differentiates, and the gyro's body rates (rad/s). Per channel and axis::

    measured_k = true_k + bias_k + std * n_k,      bias_{k+1} = bias_k + bias_walk * sqrt(dt) * m_k

with ``n_k``, ``m_k`` independent standard normal draws of one seeded generator (the same
sequence for the same seed, in the plant node and in the in-process loop), ``bias_0`` drawn once
with standard deviation ``bias_std`` (a gyro's turn-on bias). The attitude noise is added to the
Euler angles before they become the pose's quaternion. With ``latency_steps`` L the message of
step k carries the measurement taken at step k - L (the first L messages: the one of step 0).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields

import numpy as np

from quad_psmc.core.model import quaternion_from_euler

#: the channels, in the order of the measurement vector (three axes each)
CHANNELS = ('position', 'attitude', 'velocity', 'rate')
CHANNEL_UNITS = {'position': 'm', 'attitude': 'rad', 'velocity': 'm/s', 'rate': 'rad/s'}
#: the sensors' stream of the run's seed (any other random source of a run uses another stream)
SENSOR_STREAM = 0x5E2501


@dataclass(frozen=True)
class Channel:
    """The noise of one sensor channel (units: the channel's, ``CHANNEL_UNITS``).

    Parameters
    ----------
    std : float
        Standard deviation of the white noise per sample (unit).
    bias_std : float
        Standard deviation of the bias at start, drawn once per run (unit).
    bias_walk : float
        Random-walk intensity of the bias (unit per sqrt(s)): after t seconds the bias has moved by
        a normal variable of standard deviation ``bias_walk * sqrt(t)``.
    """

    std: float = 0.0
    bias_std: float = 0.0
    bias_walk: float = 0.0

    def check(self, name: str) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'sensors.{name}.{f.name} must be a finite number >= 0, got {v}')


@dataclass(frozen=True)
class SensorParams:
    """The four channels' noise and the latency of the sensor messages.

    Parameters
    ----------
    position, attitude, velocity, rate : Channel
        Motion-capture position (m), Euler angles (rad), velocity (m/s); gyro body rates (rad/s).
    latency_steps : int
        Whole control periods between a measurement and its message (0: the message of step k
        carries the state at t_k).
    """

    position: Channel = field(default_factory=Channel)
    attitude: Channel = field(default_factory=Channel)
    velocity: Channel = field(default_factory=Channel)
    rate: Channel = field(default_factory=Channel)
    latency_steps: int = 0

    def __post_init__(self):
        for name in CHANNELS:
            getattr(self, name).check(name)
        if isinstance(self.latency_steps, bool) or int(self.latency_steps) != self.latency_steps \
                or not 0 <= self.latency_steps <= 100:
            raise ValueError(f'sensors.latency_steps must be a whole number of steps in [0, 100], '
                             f'got {self.latency_steps}')

    def vector(self, key: str) -> np.ndarray:
        """``std``, ``bias_std`` or ``bias_walk`` of the 12 measured values, channel by channel."""
        return np.repeat([getattr(getattr(self, c), key) for c in CHANNELS], 3).astype(float)

    @property
    def random(self) -> bool:
        """Whether the measurements differ from the truth at all."""
        return any(np.any(self.vector(k) > 0) for k in ('std', 'bias_std', 'bias_walk'))

    def as_dict(self) -> dict:
        out = {c: {f.name: getattr(getattr(self, c), f.name) for f in fields(Channel)} for c in CHANNELS}
        out['latency_steps'] = int(self.latency_steps)
        return out

    @classmethod
    def from_dict(cls, values: dict) -> SensorParams:
        """From a profile's ``sensors`` mapping: ``{position: {std, bias_std, bias_walk}, ...,
        latency_steps}``; a missing channel or key is 0."""
        if not isinstance(values, dict):
            raise ValueError(f'sensors: expected a mapping, got {values!r}')
        unknown = sorted(set(values) - set(CHANNELS) - {'latency_steps'})
        if unknown:
            raise ValueError(f"sensors: unknown key '{unknown[0]}'; allowed: {', '.join(CHANNELS)}, latency_steps")
        chans = {}
        for c in CHANNELS:
            v = values.get(c) or {}
            if not isinstance(v, dict):
                raise ValueError(f'sensors.{c}: expected a mapping of std, bias_std, bias_walk, got {v!r}')
            bad = sorted(set(v) - {f.name for f in fields(Channel)})
            if bad:
                raise ValueError(f"sensors.{c}: unknown key '{bad[0]}'; allowed: bias_std, bias_walk, std")
            for k, x in v.items():
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise ValueError(f'sensors.{c}.{k}: expected a number, got {x!r}')
            chans[c] = Channel(**{k: float(x) for k, x in v.items()})
        lat = values.get('latency_steps', 0)
        if isinstance(lat, bool) or not isinstance(lat, (int, float)) or int(lat) != lat:
            raise ValueError(f'sensors.latency_steps: expected a whole number, got {lat!r}')
        return cls(**chans, latency_steps=int(lat))


@dataclass(frozen=True)
class Measurement:
    """One step's sensor messages as their doubles: ``pose`` = position (3), quaternion x y z w
    (the /quad/sensors/pose PoseStamped); ``twist`` = world velocity (3), body rates (3) (the
    /quad/sensors/twist TwistStamped); ``step``: the step the measurement was taken at."""

    pose: tuple
    twist: tuple
    step: int


class SensorModel:
    """Template of a sensor model: ``measure(s) -> Measurement`` once per control step, in step
    order, from the truth model's plant state ``s`` = [x, y, z (m), vx, vy, vz (m/s, world), phi,
    theta, psi (rad), p, q, r (rad/s, body)]."""

    def measure(self, s) -> Measurement:
        raise NotImplementedError


class MotionCaptureGyro(SensorModel):
    """The module docstring's sensors, seeded with the run's ``seed`` (stream SENSOR_STREAM)."""

    def __init__(self, params: SensorParams, dt: float, seed: int):
        self.params, self.dt = params, float(dt)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), SENSOR_STREAM]))
        self.std = params.vector('std')
        self.walk = params.vector('bias_walk') * math.sqrt(self.dt)
        self.bias = self.rng.standard_normal(12) * params.vector('bias_std')
        self.latency = int(params.latency_steps)
        self.pending: deque[Measurement] = deque()
        self.k = 0

    def measure(self, s) -> Measurement:
        true = np.array([s[0], s[1], s[2], s[6], s[7], s[8], s[3], s[4], s[5], s[9], s[10], s[11]], dtype=float)
        draws = self.rng.standard_normal(24)
        m = true + self.bias + self.std * draws[:12]
        self.bias = self.bias + self.walk * draws[12:]
        q = quaternion_from_euler(float(m[3]), float(m[4]), float(m[5]))
        now = Measurement((float(m[0]), float(m[1]), float(m[2]), *q), tuple(float(v) for v in m[6:12]), self.k)
        self.k += 1
        if not self.latency:
            return now
        self.pending.append(now)
        return self.pending.popleft() if len(self.pending) > self.latency else self.pending[0]

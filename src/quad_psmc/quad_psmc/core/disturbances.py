"""What the plant suffers and the controllers do not know (docs/model.md §5.6 coupling, §6.4 schedule).
No ROS.

Wind coupling: the paper adds the gust as a velocity disturbance without a coupling law, and
Table 1's drag (5.6e-4 N per m/s) would turn even a severe gust into micro-newtons. The plant
therefore takes an explicit coupling: ``F_w = K_f * v_gust`` (world frame, N per m/s of gust
velocity) and ``tau_w = K_t * omega_gust`` (body frame, N m per rad/s of gust rate). The gust acts
additively, as the paper's ``w_i(t)`` in eq. 7; the vehicle's own airspeed drag stays Table 1's
``K_ft v`` so that calm-air runs are unchanged by the coupling. Defaults and their justification
are in the README ("Wind and uncertainty").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DEFAULT_FORCE_GAIN = (0.2, 0.2, 0.2)       # N per m/s
DEFAULT_TORQUE_GAIN = (0.02, 0.02, 0.002)  # N m per rad/s


def _vec(name, value, n=3, nonneg=True):
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        arr = np.array([math.nan])          # not numbers: the same one-line error below
    if arr.size != n or not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0)):
        raise ValueError(f"'{name}' needs {n} finite{' non-negative' if nonneg else ''} values, got {value!r}")
    return arr


@dataclass
class WindCoupling:
    force_gain: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_FORCE_GAIN))
    torque_gain: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_TORQUE_GAIN))

    def __post_init__(self):
        self.force_gain = _vec('wind_coupling.force_gain', self.force_gain)
        self.torque_gain = _vec('wind_coupling.torque_gain', self.torque_gain)

    def wrench(self, wind6) -> tuple[tuple, tuple]:
        """(force world, torque body) for a wind sample ``[u, v, w, p, q, r]``."""
        w = wind6
        kf, kt = self.force_gain, self.torque_gain
        return ((kf[0] * w[0], kf[1] * w[1], kf[2] * w[2]), (kt[0] * w[3], kt[1] * w[4], kt[2] * w[5]))


@dataclass
class UncertaintySchedule:
    """Case 3 (docs/model.md §6): ``m~ = m (1 + a sin(f t) + gamma)``,
    ``I~ = (1 + a sin(f t) + inertia_error) I`` inside ``mass_window``; ``u~ = u + du_scale du``
    inside ``du_window``. ``gamma`` is drawn once from ``U(-0.125, 0.125)`` with ``seed`` (or
    given). ``inertia_error`` (default 0) and ``du_scale`` (default 1) are the robustness
    envelope's scalars; at their defaults every value is the one computed without them, bit for bit.

    ``du`` enters before the rotor mixer by default (the rotors realise ``u + du`` within their
    limits). After the mixer, case 3's ``du = [2, 0.5, 0.5, 0.05]`` would be an external wrench of
    85 % of the roll/pitch authority plus 99 % of the yaw authority at once, which no controller
    can reject with clipped rotors (measured: every mode diverges); ``du_after_mixer`` keeps
    that variant available."""

    mass_window: tuple = (0.0, 0.0)
    amplitude: float = 0.4
    frequency: float = 0.5
    gamma: float | None = None
    du_window: tuple = (0.0, 0.0)
    du: tuple = (0.0, 0.0, 0.0, 0.0)
    seed: int = 0
    du_after_mixer: bool = False
    inertia_error: float = 0.0
    du_scale: float = 1.0

    def __post_init__(self):
        for name in ('mass_window', 'du_window'):
            w = tuple(float(v) for v in getattr(self, name))
            if len(w) != 2 or not all(math.isfinite(v) for v in w) or w[1] < w[0]:
                raise ValueError(f"uncertainty '{name}' must be [start, end] with end >= start, got {list(w)}")
            setattr(self, name, w)
        self.du = tuple(_vec('uncertainty.du', self.du, n=4, nonneg=False))
        self.inertia_error, self.du_scale = float(self.inertia_error), float(self.du_scale)
        if not (math.isfinite(self.du_scale) and math.isfinite(self.inertia_error) and self.inertia_error > -1):
            raise ValueError("uncertainty 'inertia_error' must be finite and > -1, 'du_scale' finite, got "
                             f'{self.inertia_error}, {self.du_scale}')
        self.du_applied = tuple(self.du_scale * d for d in self.du)   # x * 1.0 == x: no change at the default
        if self.gamma is None:
            rng = np.random.Generator(np.random.PCG64(int(self.seed)))
            self.gamma = -0.125 + 0.25 * float(rng.random())
        if not (math.isfinite(self.amplitude) and 0 <= self.amplitude < 1):
            raise ValueError(f"uncertainty 'amplitude' must be in [0, 1), got {self.amplitude}")

    @property
    def active(self) -> bool:
        return self.mass_window[1] > self.mass_window[0] or self.du_window[1] > self.du_window[0]

    def at(self, t: float, mass: float, inertia) -> dict:
        """Keyword arguments for ``Plant.step`` at time t."""
        out = {}
        if self.mass_window[0] <= t < self.mass_window[1]:
            fac = 1 + self.amplitude * math.sin(self.frequency * t)
            out['mass'] = mass * (fac + self.gamma)
            out['inertia'] = tuple((fac + self.inertia_error) * i for i in inertia)   # fac + 0.0 == fac
        if self.du_window[0] <= t < self.du_window[1]:
            out['input_disturbance'] = self.du_applied
            out['disturbance_after_mixer'] = self.du_after_mixer
        return out


class RecordedWind:
    """Gusts replayed from samples, e.g. the /quad/wind of an earlier run's bag (scenario key
    ``wind: {from_bag: PATH}``): the interface of ``DrydenWind`` (``step()`` gives the next step's
    ``[u, v, w, p, q, r]``), the recorded values bit for bit; a step without a sample is calm."""

    def __init__(self, t_ns, values, dt: float, source: str = ''):
        self.t_ns = np.asarray(t_ns, dtype=np.int64)
        self.values = np.asarray(values, dtype=float).reshape(len(self.t_ns), 6)
        self.dt_ns = int(round(dt * 1e9))
        self.source = source
        self._by_ns = {int(t): i for i, t in enumerate(self.t_ns)}
        self.k = 0

    def restart(self) -> RecordedWind:
        """The same samples from step 0 (one stepping object per run)."""
        return RecordedWind(self.t_ns, self.values, self.dt_ns / 1e9, self.source)

    def at_ns(self, ns: int) -> np.ndarray:
        i = self._by_ns.get(int(ns))
        return self.values[i].copy() if i is not None else np.zeros(6)

    def step(self) -> np.ndarray:
        v = self.at_ns(self.k * self.dt_ns)
        self.k += 1
        return v

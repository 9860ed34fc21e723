"""Reference trajectories (no ROS): position, velocity, acceleration, yaw and yaw rate of time.

Every trajectory starts at rest at its ``origin`` and ramps its speed up smoothly (finite,
continuous acceleration), so a vehicle starting at rest at the origin has zero initial error.
Sizes and speeds are not given by the paper; the defaults are documented in docs/scenarios.md.
"""
from __future__ import annotations

import math

import numpy as np

from quad_psmc.core.reference import Preview


def _ramp(t, t_ramp: float):
    """Arc parameter s(t) with speed ds/dt ramping 0 -> 1 by a smoothstep over t_ramp.

    Vectorised over t; returns (s, ds, dds).
    """
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    if t_ramp <= 0.0:
        return t, np.ones_like(t), np.zeros_like(t)
    x = np.minimum(t / t_ramp, 1.0)
    inside = t < t_ramp
    s = np.where(inside, t_ramp * (x**3 - 0.5 * x**4), t - 0.5 * t_ramp)
    ds = np.where(inside, 3 * x**2 - 2 * x**3, 1.0)
    dds = np.where(inside, (6 * x - 6 * x**2) / t_ramp, 0.0)
    return s, ds, dds


class Trajectory:
    """Base: subclasses implement ``_local(t) -> (p, v, a)``, each (n, 3) for a vector t of n
    times, relative to ``origin``."""

    kind = 'base'

    def __init__(self, origin=(0.0, 0.0, 0.0), yaw: float = 0.0):
        self.origin = np.asarray(origin, dtype=float)
        if self.origin.shape != (3,) or not np.all(np.isfinite(self.origin)):
            raise ValueError(f'origin needs 3 finite values, got {origin}')
        self.yaw = float(yaw)

    def _local(self, t: np.ndarray):
        raise NotImplementedError

    def preview(self, t0: float, n: int, h: float) -> Preview:
        """Samples at t0 + j h for j = 0..n-1."""
        ts = t0 + h * np.arange(n)
        p, v, a = self._local(ts)
        return Preview(ts, self.origin + p, v, a, np.full(n, self.yaw), np.zeros(n))

    def previews(self, t0s, n: int, h: float) -> list[Preview]:
        """``[preview(t0, n, h) for t0 in t0s]`` in one vectorised evaluation: the same arithmetic
        element by element, so the same values, at a fraction of the per-call numpy overhead."""
        t0s = np.asarray(t0s, dtype=float)
        ts = t0s[:, None] + (h * np.arange(n))[None, :]
        p, v, a = self._local(ts.ravel())
        shape = (len(t0s), n, 3)
        pos, v, a = self.origin + p.reshape(shape), v.reshape(shape), a.reshape(shape)
        return [Preview(ts[k], pos[k], v[k], a[k], np.full(n, self.yaw), np.zeros(n)) for k in range(len(t0s))]

    def sample(self, t: float):
        """(pos, vel, acc, yaw, yaw_rate) at time t."""
        r = self.preview(t, 1, 0.0)
        return r.pos[0], r.vel[0], r.acc[0], float(r.yaw[0]), float(r.yaw_rate[0])


def _stack(*cols):
    return np.column_stack(cols)


class Hover(Trajectory):
    kind = 'hover'

    def _local(self, t):
        z = np.zeros((len(t), 3))
        return z, z.copy(), z.copy()


class Line(Trajectory):
    """Straight line along ``direction`` at ``speed`` m/s after a smooth ramp."""

    kind = 'line'

    def __init__(self, direction=(1.0, 1.0, 0.5), speed=0.5, t_ramp=2.0, **kw):
        super().__init__(**kw)
        d = np.asarray(direction, dtype=float)
        norm = np.linalg.norm(d)
        if not norm > 0:
            raise ValueError('line direction must be a non-zero vector')
        self.u = d / norm
        self.speed = float(speed)
        self.t_ramp = float(t_ramp)

    def _local(self, t):
        s, ds, dds = _ramp(t, self.t_ramp)
        k = self.u * self.speed
        return np.outer(s, k), np.outer(ds, k), np.outer(dds, k)


class Helix(Trajectory):
    """Helix of ``radius`` and ``period``, climbing ``climb_rate`` m/s; starts at the origin."""

    kind = 'helix'

    def __init__(self, radius=1.0, period=15.0, climb_rate=0.05, t_ramp=3.0, **kw):
        super().__init__(**kw)
        self.r = float(radius)
        self.w = 2 * math.pi / float(period)
        self.vz = float(climb_rate)
        self.t_ramp = float(t_ramp)

    def _local(self, t):
        s, ds, dds = _ramp(t, self.t_ramp)
        th, dth, ddth = self.w * s, self.w * ds, self.w * dds
        r, sn, cs = self.r, np.sin(th), np.cos(th)
        p = _stack(r * sn, r * (1 - cs), self.vz * s)
        v = _stack(r * cs * dth, r * sn * dth, self.vz * ds)
        a = _stack(r * (-sn * dth**2 + cs * ddth), r * (cs * dth**2 + sn * ddth), self.vz * dds)
        return p, v, a


class Figure8(Trajectory):
    """Inclined figure-8 (lemniscate of Gerono): x = A sin th, y = B sin th cos th, z = C sin th."""

    kind = 'figure8'

    def __init__(self, size_x=2.0, size_y=1.0, incline=0.5, period=20.0, t_ramp=3.0, **kw):
        super().__init__(**kw)
        self.ax, self.ay, self.az = float(size_x), float(size_y), float(incline)
        self.w = 2 * math.pi / float(period)
        self.t_ramp = float(t_ramp)

    def _local(self, t):
        s, ds, dds = _ramp(t, self.t_ramp)
        th, dth, ddth = self.w * s, self.w * ds, self.w * dds
        sn, cs, s2, c2 = np.sin(th), np.cos(th), np.sin(2 * th), np.cos(2 * th)
        # y = B/2 sin(2 th)
        p = _stack(self.ax * sn, 0.5 * self.ay * s2, self.az * sn)
        v = _stack(self.ax * cs * dth, self.ay * c2 * dth, self.az * cs * dth)
        a = _stack(self.ax * (-sn * dth**2 + cs * ddth), self.ay * (-2 * s2 * dth**2 + c2 * ddth),
                   self.az * (-sn * dth**2 + cs * ddth))
        return p, v, a


class Square(Trajectory):
    """Square of side ``side`` at height ``altitude``, corner to corner with minimum-jerk
    (quintic) rest-to-rest segments of ``segment_time`` s; a first segment climbs from the origin.
    Finite, continuous acceleration everywhere; the vehicle pauses at each corner by design.
    """

    kind = 'square'

    def __init__(self, side=2.0, altitude=1.0, segment_time=5.0, **kw):
        super().__init__(**kw)
        L, z = float(side), float(altitude)
        self.points = np.array([[0, 0, 0], [0, 0, z], [L, 0, z], [L, L, z], [0, L, z], [0, 0, z]], float)
        self.T = float(segment_time)
        if not self.T > 0:
            raise ValueError('square segment_time must be > 0')

    def _local(self, t):
        t = np.maximum(np.asarray(t, dtype=float), 0.0)
        n_seg = len(self.points) - 1
        i = (t // self.T).astype(int)
        # after the first lap: repeat the loop over the square's four sides
        i = np.where(i >= n_seg, 1 + (i - 1) % (n_seg - 1), i)
        tau = (t % self.T) / self.T
        p0, d = self.points[i], self.points[i + 1] - self.points[i]
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / self.T
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / self.T**2
        return p0 + d * s[:, None], d * ds[:, None], d * dds[:, None]


TRAJECTORIES = {cls.kind: cls for cls in (Hover, Line, Helix, Figure8, Square)}


def trajectory_params(kind: str) -> dict:
    """The shape parameters of trajectory ``kind`` with their defaults (besides origin and yaw)."""
    import inspect
    sig = inspect.signature(TRAJECTORIES[kind].__init__)
    return {n: p.default for n, p in sig.parameters.items()
            if n not in ('self', 'kw', 'origin', 'yaw') and p.default is not inspect.Parameter.empty}


def make_trajectory(kind: str, **params) -> Trajectory:
    """Build a trajectory by name; unknown names or parameters give a one-line ValueError."""
    if kind not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory '{kind}'; valid: {', '.join(sorted(TRAJECTORIES))}")
    try:
        return TRAJECTORIES[kind](**params)
    except TypeError as exc:
        raise ValueError(f"bad parameter for trajectory '{kind}': {exc}") from None

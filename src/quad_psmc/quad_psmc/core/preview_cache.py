"""The reference previews of a run, computed once per process and reused by later runs of the same
trajectory (a campaign worker flies every seed, mode and gain set of a scenario on it).

A trajectory is a pure function of time, so the preview of step k is the same in every run with
the same trajectory, control period, preview rows and spacing. ``CachedTrajectory`` answers the
loop's ``preview(k dt, rows, spacing)`` from a table built by ``Trajectory.previews`` (one
vectorised evaluation, the same values bit for bit: test_trajectories) and kept in a bounded
process-wide cache; any other call goes to the trajectory itself. The tables are read-only.
"""
from __future__ import annotations

from collections import OrderedDict

from quad_psmc.core.reference import Preview
from quad_psmc.core.trajectories import Trajectory, make_trajectory

#: tables kept per process (one is ~4 MB for 3000 steps of 16 rows)
CACHE_SIZE = 8
_TABLES: OrderedDict = OrderedDict()


def clear() -> None:
    """Forget every table of this process."""
    _TABLES.clear()


def tables() -> int:
    """How many tables this process holds."""
    return len(_TABLES)


def _key(value):
    if isinstance(value, dict):
        return tuple(sorted((k, _key(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(_key(v) for v in value)
    return value


def _table(traj: Trajectory, key: tuple, dt: float, steps: int, rows: int, spacing: float) -> list[Preview]:
    full = key + (dt, steps, rows, spacing)
    table = _TABLES.get(full)
    if table is None:
        table = traj.previews([k * dt for k in range(steps)], rows, spacing)
        for ref in table:
            for a in (ref.t, ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate):
                a.flags.writeable = False
        _TABLES[full] = table
        while len(_TABLES) > CACHE_SIZE:
            _TABLES.popitem(last=False)
    else:
        _TABLES.move_to_end(full)
    return table


class CachedTrajectory:
    """``make_trajectory(**spec)`` whose previews at ``k dt`` (k < ``steps``) come from the cache."""

    def __init__(self, spec: dict, dt: float, steps: int):
        self.traj = make_trajectory(**spec)
        self.key, self.dt, self.steps = ('trajectory', _key(spec)), float(dt), int(steps)
        self._tables: dict = {}

    def preview(self, t0: float, n: int, h: float) -> Preview:
        k = int(round(t0 / self.dt))
        if 0 <= k < self.steps and k * self.dt == t0:
            table = self._tables.get((n, h))
            if table is None:
                table = self._tables[n, h] = _table(self.traj, self.key, self.dt, self.steps, n, h)
            return table[k]
        return self.traj.preview(t0, n, h)

    def __getattr__(self, name):          # everything else is the trajectory's
        return getattr(self.traj, name)

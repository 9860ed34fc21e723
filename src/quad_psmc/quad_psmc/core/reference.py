"""The reference over a horizon that every controller reads (``Preview``), and its resampling
to a controller's own step. No ROS."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Preview:
    """Reference over a horizon: row 0 is the current step k, row j is step k + j.

    ``pos, vel, acc`` are (n, 3) world-frame arrays; ``yaw, yaw_rate`` are (n,). ``rows``, when
    given, is the one (n, 12) array all of them are views of (a decoded message): ``is_finite``
    then checks it once.
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    rows: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.t)

    def is_finite(self) -> bool:
        # a NaN or inf anywhere makes the sum non-finite: one reduction per array, no temporaries
        if self.rows is not None:
            return math.isfinite(self.rows.sum())
        return all(math.isfinite(a.sum()) for a in (self.t, self.pos, self.vel, self.acc, self.yaw, self.yaw_rate))



def resample(ref: Preview, n: int, step: float) -> Preview:
    """The reference at t0 + j*step, j < n. Rows are picked when ``step`` is a whole multiple of
    the preview's spacing (exact); otherwise interpolated, and held past the preview's end."""
    if n == 1:
        return Preview(ref.t[:1], ref.pos[:1], ref.vel[:1], ref.acc[:1], ref.yaw[:1], ref.yaw_rate[:1])
    if len(ref) > 1:
        m = step / (ref.t[1] - ref.t[0])
        if abs(m - round(m)) < 1e-6 and round(m) >= 1 and (n - 1) * round(m) < len(ref):
            idx = slice(0, (n - 1) * round(m) + 1, round(m))
            return Preview(ref.t[idx], ref.pos[idx], ref.vel[idx], ref.acc[idx], ref.yaw[idx], ref.yaw_rate[idx])
    ts = ref.t[0] + step * np.arange(n)

    def interp(a):
        return np.column_stack([np.interp(ts, ref.t, a[:, i]) for i in range(a.shape[1])])
    return Preview(ts, interp(ref.pos), interp(ref.vel), interp(ref.acc), np.interp(ts, ref.t, ref.yaw),
                   np.interp(ts, ref.t, ref.yaw_rate))


def flatness_attitude(acc, yaw, g: float):
    """Roll/pitch (and thrust/mass) that realise the reference acceleration for the given yaw.

    ``V = a + g e_z``; ``phi = asin((V1 s_psi - V2 c_psi)/|V|)``, ``theta = atan2(V1 c_psi + V2 s_psi, V3)``
    (the same eq. 17-19 reading as DSMC). Vectorised over rows.
    """
    acc = np.atleast_2d(np.asarray(acc, dtype=float))
    yaw = np.atleast_1d(np.asarray(yaw, dtype=float))
    V = acc + np.array([0.0, 0.0, g])
    V[:, 2] = np.maximum(V[:, 2], 1e-3)  # never ask for a downward thrust
    nV = np.linalg.norm(V, axis=1)
    c, s = np.cos(yaw), np.sin(yaw)
    phi = np.arcsin(np.clip((V[:, 0] * s - V[:, 1] * c) / nV, -1.0, 1.0))
    theta = np.arctan2(V[:, 0] * c + V[:, 1] * s, V[:, 2])
    return phi, theta, nV

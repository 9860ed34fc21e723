"""Discrete sliding mode control (paper 2.2.1, derived consistently as docs/model.md §4 asks).

Per channel i (x, y, z, phi, theta, psi): surface ``s = e_v + lambda e_p`` with ``e = r - x``;
Gao's reaching law with the pseudo-sign ``s[k+1] = (1 - h sigma) s - h mu psign(s)``; the
velocity wanted at k+1 is ``v = r_v[k+1] + lambda e_p[k+1] - s[k+1]`` with the one-step
prediction ``e_p[k+1] = r_p[k+1] - (x_p + h x_v)``; the acceleration wanted is
``a = (v - x_v)/h`` and ``V = a - f(x)``. (Equivalently ``a = r_a + lambda e_v + sigma s + mu psign(s)``.)

Thrust and attitude references (eqs. 17-19): ``T = m |V_1..3|``; from ``R e_z = m V / T``
rotated by ``-psi``: ``phi_d = asin((V1 s_psi - V2 c_psi) m / T)`` and
``theta_d = atan2(V1 c_psi + V2 s_psi, V3)``. We use the *measured* yaw psi here (the paper
writes psi_d): it makes ``R(phi_d, theta_d, psi) e_z`` exactly the wanted thrust direction also
while yaw is still converging (case 1 starts at psi = 40 deg, psi_d = 0).
"""
from __future__ import annotations

import math

import numpy as np

from quad_psmc.core.state import PHID, PSI, PSID, THETAD
from quad_psmc.core.model import QuadParams, wrap_angle
from quad_psmc.controllers.base import ControlOutput, Controller, FilteredDifference, thrust_and_attitude
from quad_psmc.controllers.gains import attitude_gains, check_gain_vector
from quad_psmc.core.reference import Preview
from quad_psmc.controllers.search import Range

GAIN_KEYS = ('lambda', 'mu', 'sigma', 'eta', 'saturate', 'rate_filter_tau', 'max_tilt_deg')

#: tuning search space (controllers.search): per channel group x=y, z, roll=pitch, yaw; log scale.
#: eta stays at Table 2's 0.05; sigma < 1/h (h = 0.01 s) by construction.
SEARCH_SPACE = {
    'lambda_xy': Range('lambda', (0, 1), 0.5, 100.0),
    'lambda_z': Range('lambda', (2,), 0.5, 100.0),
    'lambda_rp': Range('lambda', (3, 4), 0.5, 100.0),
    'lambda_yaw': Range('lambda', (5,), 0.5, 100.0),
    'mu_xy': Range('mu', (0, 1), 0.01, 20.0),
    'mu_z': Range('mu', (2,), 0.01, 20.0),
    'mu_rp': Range('mu', (3, 4), 0.01, 20.0),
    'mu_yaw': Range('mu', (5,), 0.01, 20.0),
    'sigma_xy': Range('sigma', (0, 1), 0.01, 80.0),
    'sigma_z': Range('sigma', (2,), 0.01, 80.0),
    'sigma_rp': Range('sigma', (3, 4), 0.01, 80.0),
    'sigma_yaw': Range('sigma', (5,), 0.01, 80.0),
}


def psign(s, eta):
    """Paper eq. 20: ``s / (|s| + eta)``."""
    return s / (abs(s) + eta)


class DSMC(Controller):
    name = 'dsmc'
    horizon = 0   # row 0 of the preview is all it needs
    gain_keys = GAIN_KEYS

    def __init__(self, params: QuadParams, dt: float, gains: dict):
        super().__init__(params, dt, gains)
        g = self.gains
        self.lam = check_gain_vector('lambda', g['lambda'])
        self.mu = check_gain_vector('mu', g['mu'], positive=False)
        self.sigma = check_gain_vector('sigma', g['sigma'], positive=False)
        self.eta = float(g['eta'])
        if not (math.isfinite(self.eta) and self.eta > 0):
            raise ValueError(f"gain 'eta' must be > 0, got {self.eta}")
        if np.any(dt * self.sigma >= 1):
            raise ValueError(f"gain 'sigma' must satisfy 0 <= h sigma < 1 (h = {dt}), got {self.sigma.tolist()}")
        self.saturate = bool(g['saturate'])
        self.rate_tau, self.max_tilt = attitude_gains(g)
        self.u_lo, self.u_hi = params.u_min, params.u_max
        self.reset()

    def reset(self) -> None:
        self._att_rate = FilteredDifference(self.dt, self.rate_tau, 2)

    def _channel(self, i, r_p, r_v, r_p1, r_v1, x_p, x_v):
        """Acceleration wanted by channel i (docs/model.md §4); errors on angles are wrapped for yaw."""
        h = self.dt
        e_p = r_p - x_p
        if i == 5:
            e_p = wrap_angle(e_p)
        s = (r_v - x_v) + self.lam[i] * e_p
        s_next = (1 - h * self.sigma[i]) * s - h * self.mu[i] * psign(s, self.eta)
        e_p1 = r_p1 - (x_p + h * x_v)
        if i == 5:
            e_p1 = wrap_angle(e_p1)
        v = r_v1 + self.lam[i] * e_p1 - s_next
        return (v - x_v) / h, s

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        p, h = self.p, self.dt
        x = np.asarray(x, dtype=float)
        surfaces = np.zeros(6)
        V = np.zeros(3)
        drag = (p.kx, p.ky, p.kz)
        for i in range(3):
            r_p, r_v = ref.pos[0, i], ref.vel[0, i]
            # r[k+1] from the reference's own derivatives (exact to O(h^3 jerk))
            r_a = ref.acc[0, i]
            r_p1, r_v1 = r_p + h * r_v + 0.5 * h * h * r_a, r_v + h * r_a
            a, surfaces[i] = self._channel(i, r_p, r_v, r_p1, r_v1, x[2 * i], x[2 * i + 1])
            V[i] = a + drag[i] / p.m * x[2 * i + 1]   # V = a - f(x), f = -k/m v
        V[2] += p.g
        # Never a downward-pointing thrust (theta_d would flip); tilt limited by max_tilt.
        T, phi_d, theta_d = thrust_and_attitude(V, x[PSI], p.m, self.max_tilt)
        psi_d, psi_rate_d = float(ref.yaw[0]), float(ref.yaw_rate[0])
        att_rate = self._att_rate.update([phi_d, theta_d])
        # attitude channels: r[k+1] extrapolated with the filtered rate (no reference acceleration)
        refs = ((phi_d, att_rate[0]), (theta_d, att_rate[1]), (psi_d, psi_rate_d))
        inertia = (p.Ix, p.Iy, p.Iz)
        f_ang = ((p.Iy - p.Iz) / p.Ix * x[THETAD] * x[PSID],
                 (p.Iz - p.Ix) / p.Iy * x[PHID] * x[PSID],
                 (p.Ix - p.Iy) / p.Iz * x[PHID] * x[THETAD])
        tau = np.zeros(3)
        for j, (r_p, r_v) in enumerate(refs):
            i = 3 + j
            r_p1, r_v1 = r_p + h * r_v, r_v
            a, surfaces[i] = self._channel(i, r_p, r_v, r_p1, r_v1, x[6 + 2 * j], x[7 + 2 * j])
            tau[j] = inertia[j] * (a - f_ang[j])
        u = np.array([T, tau[0], tau[1], tau[2]])
        saturated = False
        if self.saturate:
            clipped = np.clip(u, self.u_lo, self.u_hi)
            saturated = bool(np.any(clipped != u))
            u = clipped
        return ControlOutput(u=u, attitude_ref=np.array([phi_d, theta_d, psi_d]),
                             info={'surfaces': surfaces, 'saturated': saturated})

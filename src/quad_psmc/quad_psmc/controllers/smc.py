"""Continuous-time sliding mode control (Table 3's SMC): the continuous counterpart of DSMC.

Per channel i (x, y, z, phi, theta, psi), ``e = r - x``: Slotine's surface ``s = e_dot + lambda e``
with a boundary layer, and the acceleration wanted

    a = r_ddot + lambda e_dot + k sat(s / phi) + eta s,      sat(z) = clip(z, -1, 1)

so that ``s_dot = -k sat(s/phi) - eta s`` (+ the model error). Position: ``V = a + k_drag/m x_dot``
(+ g on z) -> thrust and desired roll/pitch exactly as DSMC (``base.thrust_and_attitude``, measured
yaw); desired-angle rates by the same filtered difference, desired-angle accelerations taken as 0;
torques ``tau = J (a - f(x))`` with the gyroscopic terms of docs/model.md §3 compensated.

``CascadeController`` is the shared position -> attitude structure (also used by ``ibc.IBC``):
a subclass gives only ``_accel(i, e, e_dot, r_ddot)``, the acceleration wanted by channel i.
"""
from __future__ import annotations

import numpy as np

from quad_psmc.core.state import PHID, PSI, PSID, THETAD
from quad_psmc.core.model import QuadParams, wrap_angle
from quad_psmc.controllers.base import ControlOutput, Controller, FilteredDifference, thrust_and_attitude
from quad_psmc.controllers.gains import attitude_gains, check_gain_vector
from quad_psmc.core.reference import Preview
from quad_psmc.controllers.search import Range

COMMON_KEYS = ('rate_filter_tau', 'max_tilt_deg')


class CascadeController(Controller):
    """Position loop -> (T, phi_d, theta_d) -> attitude loop -> torques; one law per channel."""

    gain_keys: tuple = COMMON_KEYS

    def __init__(self, params: QuadParams, dt: float, gains: dict):
        super().__init__(params, dt, gains)
        g = self.gains
        self.rate_tau, self.max_tilt = attitude_gains(g)
        self._set_gains(g)
        self.reset()

    def _set_gains(self, g: dict) -> None:
        raise NotImplementedError

    def reset(self) -> None:
        self._att_rate = FilteredDifference(self.dt, self.rate_tau, 2)

    def _accel(self, i: int, e: float, e_dot: float, r_ddot: float) -> float:
        raise NotImplementedError

    def _info(self) -> dict:
        return {}

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        p = self.p
        x = np.asarray(x, dtype=float)
        V = np.zeros(3)
        drag = (p.kx, p.ky, p.kz)
        for i in range(3):
            e = ref.pos[0, i] - x[2 * i]
            e_dot = ref.vel[0, i] - x[2 * i + 1]
            a = self._accel(i, e, e_dot, ref.acc[0, i])
            V[i] = a + drag[i] / p.m * x[2 * i + 1]   # V = a - f(x), f = -k/m v
        V[2] += p.g
        T, phi_d, theta_d = thrust_and_attitude(V, x[PSI], p.m, self.max_tilt)
        att_rate = self._att_rate.update([phi_d, theta_d])
        psi_d, psi_rate_d = float(ref.yaw[0]), float(ref.yaw_rate[0])
        psi_acc_d = 0.0   # the preview carries no yaw acceleration
        refs = ((phi_d, att_rate[0], 0.0), (theta_d, att_rate[1], 0.0), (psi_d, psi_rate_d, psi_acc_d))
        inertia = (p.Ix, p.Iy, p.Iz)
        f_ang = ((p.Iy - p.Iz) / p.Ix * x[THETAD] * x[PSID],
                 (p.Iz - p.Ix) / p.Iy * x[PHID] * x[PSID],
                 (p.Ix - p.Iy) / p.Iz * x[PHID] * x[THETAD])
        tau = np.zeros(3)
        for j, (r_p, r_v, r_a) in enumerate(refs):
            e = r_p - x[6 + 2 * j]
            if j == 2:
                e = wrap_angle(e)
            a = self._accel(3 + j, e, r_v - x[7 + 2 * j], r_a)
            tau[j] = inertia[j] * (a - f_ang[j])
        return ControlOutput(u=np.array([T, tau[0], tau[1], tau[2]]),
                             attitude_ref=np.array([phi_d, theta_d, psi_d]), info=self._info())


#: tuning search space (controllers.search): per channel group x=y, z, roll=pitch, yaw; log scale;
#: the boundary layer phi stays at the hand set's (the paper gives no SMC gains).
SEARCH_SPACE = {
    'lambda_xy': Range('lambda', (0, 1), 0.5, 100.0),
    'lambda_z': Range('lambda', (2,), 0.5, 100.0),
    'lambda_rp': Range('lambda', (3, 4), 0.5, 100.0),
    'lambda_yaw': Range('lambda', (5,), 0.5, 100.0),
    'k_xy': Range('k', (0, 1), 0.01, 20.0),
    'k_z': Range('k', (2,), 0.01, 20.0),
    'k_rp': Range('k', (3, 4), 0.01, 20.0),
    'k_yaw': Range('k', (5,), 0.01, 20.0),
    'eta_xy': Range('eta', (0, 1), 0.1, 100.0),
    'eta_z': Range('eta', (2,), 0.1, 100.0),
    'eta_rp': Range('eta', (3, 4), 0.1, 1000.0),     # widened: a best sat at 100 (docs/tuning.md)
    'eta_yaw': Range('eta', (5,), 0.1, 100.0),
}


class SMC(CascadeController):
    name = 'smc'
    horizon = 0   # row 0 of the preview is all it needs
    gain_keys = ('lambda', 'k', 'phi', 'eta') + COMMON_KEYS

    def _set_gains(self, g: dict) -> None:
        self.lam = check_gain_vector('lambda', g['lambda'])
        self.k = check_gain_vector('k', g['k'], positive=False)
        self.phi = check_gain_vector('phi', g['phi'])
        self.eta = check_gain_vector('eta', g['eta'], positive=False)
        self._s = np.zeros(6)

    def _accel(self, i, e, e_dot, r_ddot):
        s = e_dot + self.lam[i] * e
        self._s[i] = s
        return r_ddot + self.lam[i] * e_dot + self.k[i] * min(1.0, max(-1.0, s / self.phi[i])) + self.eta[i] * s

    def _info(self):
        return {'surfaces': self._s.copy()}


"""Integral backstepping control (Table 3's IBC; Bouabdallah & Siegwart 2007).

Per channel i (x, y, z, phi, theta, psi), with ``e1 = r - x``:

    chi[k]  = clip(chi[k-1] + h e1[k], -chi_max, chi_max)  if |e1[k]| <= int_band, else chi[k-1]
              (integral; anti-windup: conditional integration and a clamp)
    alpha   = r_dot + c1 e1 + lambda chi                        (virtual velocity)
    e2      = alpha - x_dot
    a       = r_ddot + c1 (r_dot - x_dot) + (1 + lambda) e1 + c2 e2

With ``x_ddot = a`` the errors obey ``chi' = e1``, ``e1' = -c1 e1 - lambda chi + e2``,
``e2' = -e1 - c2 e2``, and ``L = (e1^2 + lambda chi^2 + e2^2)/2`` has ``L' = -c1 e1^2 - c2 e2^2``.
A constant acceleration disturbance d settles at ``e1 = 0``, ``e2 = -d/c2``, ``chi = e2/lambda``:
no position/angle offset. Thrust, desired attitude, rate filter and gyroscopic compensation are
those of ``smc.CascadeController`` (same as DSMC). Equations and gains: docs/ibc_smc.md.
"""
from __future__ import annotations

import numpy as np

from quad_psmc.controllers.gains import check_gain_vector
from quad_psmc.controllers.search import Range
from quad_psmc.controllers.smc import COMMON_KEYS, CascadeController


#: tuning search space (controllers.search): per channel group x=y, z, roll=pitch, yaw; log scale;
#: the anti-windup band and clamp stay at the hand set's (the paper gives no IBC gains).
SEARCH_SPACE = {
    'c1_xy': Range('c1', (0, 1), 0.1, 100.0),
    'c1_z': Range('c1', (2,), 0.1, 100.0),
    'c1_rp': Range('c1', (3, 4), 0.1, 100.0),
    'c1_yaw': Range('c1', (5,), 0.1, 100.0),
    'c2_xy': Range('c2', (0, 1), 0.1, 100.0),
    'c2_z': Range('c2', (2,), 0.1, 100.0),
    'c2_rp': Range('c2', (3, 4), 0.1, 100.0),
    'c2_yaw': Range('c2', (5,), 0.1, 100.0),
    'lambda_xy': Range('lambda', (0, 1), 0.1, 100.0),
    'lambda_z': Range('lambda', (2,), 0.1, 100.0),
    'lambda_rp': Range('lambda', (3, 4), 0.1, 100.0),
    'lambda_yaw': Range('lambda', (5,), 0.1, 100.0),
}


class IBC(CascadeController):
    name = 'ibc'
    horizon = 0   # row 0 of the preview is all it needs
    gain_keys = ('c1', 'c2', 'lambda', 'chi_max', 'int_band') + COMMON_KEYS

    def _set_gains(self, g: dict) -> None:
        self.c1 = check_gain_vector('c1', g['c1'])
        self.c2 = check_gain_vector('c2', g['c2'])
        self.lam = check_gain_vector('lambda', g['lambda'], positive=False)
        self.chi_max = check_gain_vector('chi_max', g['chi_max'])
        self.int_band = check_gain_vector('int_band', g['int_band'])

    def reset(self) -> None:
        super().reset()
        self.chi = np.zeros(6)

    def _accel(self, i, e1, e1_dot, r_ddot):
        # anti-windup: integrate only inside the band |e1| <= int_band, and clamp |chi| <= chi_max
        chi = self.chi[i]
        if abs(e1) <= self.int_band[i]:
            chi = min(self.chi_max[i], max(-self.chi_max[i], chi + self.dt * e1))
            self.chi[i] = chi
        # e1_dot = r_dot - x_dot, so alpha - x_dot = e1_dot + c1 e1 + lambda chi
        e2 = e1_dot + self.c1[i] * e1 + self.lam[i] * chi
        return r_ddot + self.c1[i] * e1_dot + (1.0 + self.lam[i]) * e1 + self.c2[i] * e2

    def _info(self):
        return {'integral': self.chi.copy()}

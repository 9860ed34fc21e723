"""Nonlinear MPC (paper 2.2.2): direct multiple shooting, RK4, cost eq. 22.

``min sum_{k<N} ||r_k - x_k||_Q^2 + ||u_ref,k - u_k||_R^2 + ||r_N - x_N||_H^2`` subject to the
controllers' model discretised with step ``h`` (``prediction_step``), ``x_0 = x(t)``, the input box of
eq. 28 and ``|phi|, |theta| <= pi/2``, ``psi in [-pi, pi]``. ``r_k`` holds position and velocity from
the trajectory, ``phi_d, theta_d`` from the flatness of the reference acceleration and yaw (their
rates by finite differences over the horizon, or 0), ``psi_d`` and its rate.
``u_ref = [m |a + g e_z|, 0, 0, 0]``. See docs/mpc.md for the solvers and the two parameter sets.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from quad_psmc.controllers.defaults import GAIN_DEFAULTS
from quad_psmc.controllers.ocp import NU, NX, OCPCosts, PredictiveController, gain_float, gain_vector
from quad_psmc.controllers.search import MPC_STRUCTURE, Range

N_STAGE = NX + NU          # r_k, u_ref_k
N_GLOB = NX + NU + NX      # Q, R, H

#: tuning search space (controllers.search): NMPC's state weights Q (x=y, their rates, z, its
#: rate, roll=pitch, their rates, yaw, its rate) and the terminal scale H = H_scale Q; log scale.
#: The structure (solver, prediction step, horizon, integrator: controllers.search.MPC_STRUCTURE) is
#: searched too, at a per-step compute cap; R stays at the hand set's.
SEARCH_SPACE = {
    'Q_xy': Range('Q', (0, 2), 0.1, 1000.0),
    'Q_vxy': Range('Q', (1, 3), 0.01, 100.0),
    'Q_z': Range('Q', (4,), 0.1, 1000.0),
    'Q_vz': Range('Q', (5,), 0.01, 100.0),
    'Q_rp': Range('Q', (6, 8), 0.01, 100.0),
    'Q_prq': Range('Q', (7, 9), 0.001, 10.0),
    'Q_yaw': Range('Q', (10,), 0.1, 1000.0),
    'Q_r': Range('Q', (11,), 0.01, 100.0),
    'H_scale': Range('H_scale', None, 1.0, 100.0),
    **MPC_STRUCTURE,
}


def _wsq(w, e):
    return ca.sum1(w * e**2)


def _stage_cost(x, u, pk, glob):
    r, ur = pk[:NX], pk[NX:NX + NU]
    Q, R = glob[:NX], glob[NX:NX + NU]
    return _wsq(Q, r - x) + _wsq(R, ur - u)


def _terminal_cost(x, pk, glob, _e):
    return _wsq(glob[NX + NU:], pk[:NX] - x)


class NMPC(PredictiveController):
    name = 'nmpc'
    #: Table 2's weights; the terminal weight as ``H`` or as ``H_scale`` x Q (both None: H = 10 Q)
    gain_defaults = GAIN_DEFAULTS['nmpc']

    def _parse_specific(self, g: dict) -> None:
        self.Q = gain_vector(g, 'Q', NX)
        if g['H'] is not None and g['H_scale'] is not None:
            raise ValueError("gains 'H' and 'H_scale' are exclusive; give the terminal weight one way")
        if g['H'] is not None:
            self.H = gain_vector(g, 'H', NX)
        else:
            self.H = (10.0 if g['H_scale'] is None else gain_float(g, 'H_scale')) * self.Q

    def _costs(self) -> OCPCosts:
        return OCPCosts(_stage_cost, _terminal_cost, N_STAGE, N_GLOB)

    def _settings(self) -> np.ndarray:
        return np.concatenate([self.Q, self.R, self.H])

    def _stages_sx(self, x0, r, u_ref, settings):
        return ca.horzcat(r, u_ref), settings, []

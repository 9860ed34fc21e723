"""The controllers' model (docs/mpc.md, "Formulation") as CasADi expressions and its discretisations.

``model_sx`` is ``model.controller_model`` written for CasADi; ``discrete_step`` is one RK4 step (eq. 23
with the factor h) or one forward-Euler step (eq. 25c); ``numpy_step`` is an independent numpy version
used to check the shooting gaps of a solution.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from quad_psmc.core.model import QuadParams, controller_model
from quad_psmc.core.state import PHI, PHID, PSI, PSID, THETA, THETAD, XD, YD, ZD

NX, NU = 12, 4
INTEGRATORS = ('rk4', 'euler')


def model_sx(x, u, p: QuadParams):
    """The controllers' model as a CasADi expression; same as ``model.controller_model``."""
    cf, sf, ct, st = ca.cos(x[PHI]), ca.sin(x[PHI]), ca.cos(x[THETA]), ca.sin(x[THETA])
    cp, sp = ca.cos(x[PSI]), ca.sin(x[PSI])
    T = u[0]
    return ca.vertcat(
        x[XD], (cf * st * cp + sf * sp) * T / p.m - p.kx / p.m * x[XD],
        x[YD], (cf * st * sp - sf * cp) * T / p.m - p.ky / p.m * x[YD],
        x[ZD], cf * ct * T / p.m - p.g - p.kz / p.m * x[ZD],
        x[PHID], (p.Iy - p.Iz) / p.Ix * x[THETAD] * x[PSID] + u[1] / p.Ix,
        x[THETAD], (p.Iz - p.Ix) / p.Iy * x[PHID] * x[PSID] + u[2] / p.Iy,
        x[PSID], (p.Ix - p.Iy) / p.Iz * x[PHID] * x[THETAD] + u[3] / p.Iz)


def discrete_step(p: QuadParams, h: float, integrator: str) -> ca.Function:
    """``x+ = F(x, u)``: RK4 (eq. 23 with the factor h) or forward Euler (eq. 25c), one step h."""
    x, u = ca.SX.sym('x', NX), ca.SX.sym('u', NU)
    f = ca.Function('f', [x, u], [model_sx(x, u, p)])
    if integrator == 'rk4':
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    elif integrator == 'euler':
        xn = x + h * f(x, u)
    else:
        raise ValueError(f"unknown integrator '{integrator}'; allowed: {list(INTEGRATORS)}")
    return ca.Function('F', [x, u], [xn])


def numpy_step(x, u, p: QuadParams, h: float, integrator: str) -> np.ndarray:
    """Independent numpy version of ``discrete_step`` (used to check the shooting gaps)."""
    x = np.asarray(x, dtype=float)
    if integrator == 'euler':
        return x + h * controller_model(x, u, p)
    k1 = controller_model(x, u, p)
    k2 = controller_model(x + h / 2 * k1, u, p)
    k3 = controller_model(x + h / 2 * k2, u, p)
    k4 = controller_model(x + h * k3, u, p)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

"""Predictive sliding mode control (paper 2.2.3).

Same multiple-shooting structure and constraints as NMPC (integrator ``euler`` as the paper's
eq. 25c, or ``rk4``). Per channel i (x, y, z, phi, theta, psi) the predicted sliding variables are,
by definition (eq. 10; eq. 25d as printed adds ``s_pred[k]``, a typo),
``s_pred,i[j] = e_v,i[j] + lambda_i e_p,i[j]`` with ``e = r - x[j]``. The reference surfaces follow
the reaching law from the measured surface (eq. 24): ``s_ref[0] = s(x0)``,
``s_ref[j+1] = (1 - h sigma) s_ref[j] - h mu s_ref[j]`` (``reaching_law: linear``, as printed) or
``- h mu psign(s_ref[j], eta)`` (``psign``, eq. 15/20). Cost (eq. 26)::

    sum_{j<N} ||u_ref - u_j||_R^2 + ||s_pred[j] - s_ref[j]||_Ws^2 + ||s_pred[N] - s_ref[N]||_Wt^2
              + band_penalty (sum e + sum e^2)

with the soft terminal sliding band (eq. 27/28) ``|s_i[N]| <= h mu_i / (1 - h sigma_i) + e_i``,
``e >= 0``. ``h`` is the prediction step throughout. The band is reported active when
``max e > band_tol``. See docs/mpc.md for the weights and the parameter sets.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from quad_psmc.controllers.defaults import GAIN_DEFAULTS, PAPER_PSMC
from quad_psmc.controllers.ocp import (NU, NX, OCPCosts, PredictiveController, gain_bool, gain_choice, gain_float,
                                       gain_vector)
from quad_psmc.controllers.search import MPC_STRUCTURE, Range
from quad_psmc.core.state import ANGLE_RATES, ANGLES, POS, VEL

N_SURFACES = 6
PAPER = PAPER_PSMC     # Table 2's surfaces
REACHING_LAWS = ('linear', 'psign')
N_STAGE = NX + NU + N_SURFACES                 # r_k, u_ref_k, s_ref_k
_GLOB_SIZES = (NU, N_SURFACES, N_SURFACES, N_SURFACES, N_SURFACES, 1)   # R, Ws, Wt, lambda, band, penalty
N_GLOB = sum(_GLOB_SIZES)
_POS = np.array(POS + ANGLES)            # the six channels' positions and angles ...
_VEL = np.array(VEL + ANGLE_RATES)       # ... and their rates
_NO_BAND = 1e9

#: tuning search space (controllers.search): per channel group x=y, z, roll=pitch, yaw; log scale.
#: Surface weights Ws per group xyz, roll=pitch, yaw with Wt = 10 Ws (as in both the paper's and
#: the hand set). The structure (solver, prediction step, horizon, integrator: controllers.search.MPC_STRUCTURE) is
#: searched too, at a per-step compute cap; R stays at the hand set's.
#: sigma <= 15 and mu <= 20 keep h sigma < 1 and h (sigma + mu) < 2 at h = 0.05 s.
SEARCH_SPACE = {
    'lambda_xy': Range('lambda', (0, 1), 0.01, 100.0),
    'lambda_z': Range('lambda', (2,), 0.01, 1000.0),      # widened: a best sat at 88 of 100
    'lambda_rp': Range('lambda', (3, 4), 0.01, 100.0),
    'lambda_yaw': Range('lambda', (5,), 0.01, 100.0),
    'mu_xy': Range('mu', (0, 1), 0.001, 20.0),
    'mu_z': Range('mu', (2,), 0.001, 20.0),
    'mu_rp': Range('mu', (3, 4), 0.001, 20.0),
    'mu_yaw': Range('mu', (5,), 0.001, 20.0),
    'sigma_xy': Range('sigma', (0, 1), 0.05, 15.0),
    'sigma_z': Range('sigma', (2,), 0.05, 15.0),
    'sigma_rp': Range('sigma', (3, 4), 0.05, 15.0),
    'sigma_yaw': Range('sigma', (5,), 0.05, 15.0),
    'Ws_xyz': Range('Ws', (0, 1, 2), 1e-4, 1000.0, tied=(('Wt', 10.0),)),   # widened: bests sat at 0.01
    'Ws_rp': Range('Ws', (3, 4), 1e-4, 1000.0, tied=(('Wt', 10.0),)),
    'Ws_yaw': Range('Ws', (5,), 0.01, 1000.0, tied=(('Wt', 10.0),)),
    **MPC_STRUCTURE,
}


def surfaces(x, r, lam):
    """``s_i = (r_v - x_v) + lambda_i (r_p - x_p)`` for the six channels (numpy or CasADi)."""
    if isinstance(x, (ca.SX, ca.MX)):
        return ca.vertcat(*[(r[v] - x[v]) + lam[i] * (r[p] - x[p])
                            for i, (p, v) in enumerate(zip(_POS.tolist(), _VEL.tolist()))])
    x, r = np.asarray(x), np.asarray(r)
    return (r[..., _VEL] - x[..., _VEL]) + lam * (r[..., _POS] - x[..., _POS])


def reaching_law(s0, N: int, h: float, sigma, mu, eta, psign):
    """Eq. 24 over the horizon: ``[s_ref[0] .. s_ref[N]]`` from ``s_ref[0] = s0`` (numpy or CasADi);
    ``psign`` 0 (linear law) or 1 (the pseudo-sign of eqs. 15/20)."""
    s = [s0]
    for _ in range(N):
        sj = s[-1]
        reach = sj + psign * (sj / (abs(sj) + eta) - sj)
        s.append((1 - h * sigma) * sj - h * mu * reach)
    return s


def _split(glob):
    out, o = [], 0
    for n in _GLOB_SIZES:
        out.append(glob[o:o + n])
        o += n
    return out   # R, Ws, Wt, lam, band, penalty


def _stage_cost(x, u, pk, glob):
    r, ur, sr = pk[:NX], pk[NX:NX + NU], pk[NX + NU:]
    R, Ws, _, lam, _, _ = _split(glob)
    return ca.sum1(R * (ur - u)**2) + ca.sum1(Ws * (surfaces(x, r, lam) - sr)**2)


def _terminal_cost(x, pk, glob, e):
    r, sr = pk[:NX], pk[NX + NU:]
    _, _, Wt, lam, _, rho = _split(glob)
    return ca.sum1(Wt * (surfaces(x, r, lam) - sr)**2) + rho * (ca.sum1(e) + ca.sum1(e**2))


def _terminal_band(x, pk, glob, e):
    _, _, _, lam, band, _ = _split(glob)
    s = surfaces(x, pk[:NX], lam)
    c = ca.vertcat(s - e - band, s + e + band)     # <= 0 and >= 0
    return c, [-np.inf] * N_SURFACES + [0.0] * N_SURFACES, [0.0] * N_SURFACES + [np.inf] * N_SURFACES


class PSMC(PredictiveController):
    name = 'psmc'
    gain_defaults = GAIN_DEFAULTS['psmc']

    def _parse_specific(self, g: dict) -> None:
        ns = N_SURFACES
        self.lam = gain_vector(g, 'lambda', ns, positive=True)
        self.mu = gain_vector(g, 'mu', ns)
        self.sigma = gain_vector(g, 'sigma', ns)
        self.eta = gain_float(g, 'eta', lo=0.0, lo_open=True)
        self.law = gain_choice(g, 'reaching_law', REACHING_LAWS)
        self.Ws = gain_vector(g, 'Ws', ns)
        self.Wt = 10 * self.Ws if g['Wt'] is None else gain_vector(g, 'Wt', ns)
        self.band_on = gain_bool(g, 'terminal_band')
        self.band_penalty = gain_float(g, 'band_penalty')
        self.band_tol = gain_float(g, 'band_tol', lo=0.0, lo_open=True)
        h = self.h
        if np.any(h * self.sigma >= 1):
            raise ValueError(f"gain 'sigma' must satisfy 0 <= h sigma < 1 (h = prediction_step = {h:g}), "
                             f"got {self.sigma.tolist()}")
        if self.law == 'linear' and np.any(np.abs(1 - h * (self.sigma + self.mu)) >= 1):
            raise ValueError(f"gains 'sigma' + 'mu' must satisfy 0 < h (sigma + mu) < 2 for the linear "
                             f"reaching law (h = {h:g})")
        self.band = h * self.mu / (1 - h * self.sigma)
        self.band_active_total = 0

    def reset(self) -> None:
        super().reset()
        self.band_active_total = 0

    def _costs(self) -> OCPCosts:
        return OCPCosts(_stage_cost, _terminal_cost, N_STAGE, N_GLOB, terminal_ineq=_terminal_band,
                        n_slack=N_SURFACES)

    def _settings(self) -> np.ndarray:
        band = self.band if self.band_on else np.full(N_SURFACES, _NO_BAND)
        return np.concatenate([self.R, self.Ws, self.Wt, self.lam, band, [self.band_penalty],
                               self.sigma, self.mu, [self.eta, float(self.law == 'psign')]])

    def _stages_sx(self, x0, r, u_ref, settings):
        ns = N_SURFACES
        glob, rest = settings[:N_GLOB], settings[N_GLOB:]
        sigma, mu, eta, psign = rest[:ns], rest[ns:2 * ns], rest[2 * ns], rest[2 * ns + 1]
        s0 = surfaces(x0, r[0, :], _split(glob)[3])
        s_ref = ca.horzcat(*reaching_law(s0, self.N, self.h, sigma, mu, eta, psign)).T
        return ca.horzcat(r, u_ref, s_ref), glob, [s0]

    def reference_surfaces(self, s0: np.ndarray) -> np.ndarray:
        """Eq. 24 over the horizon from the measured surface, (N+1, 6)."""
        return np.array(reaching_law(np.asarray(s0, dtype=float), self.N, self.h, self.sigma, self.mu, self.eta,
                                     float(self.law == 'psign')))

    def _extras_info(self, extras) -> dict:
        return {'surfaces': extras}

    def _post(self, info: dict, sol: dict) -> None:
        e = self.ocp.unpack(sol['x'])[2]
        slack = float(np.max(e)) if e.size else 0.0
        active = bool(self.band_on and slack > self.band_tol)
        self.band_active_total += int(active)
        info['slack_max'] = slack
        info['terminal_band_active'] = active
        info['band_active_total'] = self.band_active_total

    def compute(self, x, ref):
        out = super().compute(x, ref)
        out.info.setdefault('terminal_band_active', False)
        out.info.setdefault('slack_max', float('nan'))
        out.info.setdefault('band_active_total', self.band_active_total)
        return out

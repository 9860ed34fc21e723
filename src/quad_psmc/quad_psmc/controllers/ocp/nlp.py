"""The direct multiple-shooting problem (docs/mpc.md, "Formulation"), symbolic: decision vector,
cost, constraints, bounds and the parameter layout. Solvers live in ``nlpsolver`` and ``rti``.

Two layouts of one problem::

    'nlp' (FATROP's structure detection, IPOPT):
        w = [x_0, u_0, x_1, ..., x_{N-1}, u_{N-1}, x_N, e]          e: optional terminal slacks
        g = [x_1 - F(x_0, u_0), x_0 - x0_meas, x_2 - F(x_1, u_1), ..., x_N - F(x_{N-1}, u_{N-1}),
             c_N(x_N, e)]
    'qp' (the real-time iteration's QP for HPIPM: stage variables only, e with the last input):
        w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, e, x_N]
        g = [x_1 - F(x_0, u_0), ..., x_N - F(x_{N-1}, u_{N-1}), c_N(F(x_{N-1}, u_{N-1}), e)]
        x_0 is fixed by its bounds at each solve.

The terminal rows are the same function of the same point once the dynamics hold. Input box (eq. 28)
and the angle box (``|phi|, |theta| <= pi/2``, ``psi in [-pi, pi]``) are simple bounds on ``u_k`` and
``x_1 .. x_N``. The parameter vector is ``[x0 (12), p_0 .. p_N, glob]``: everything that changes from
step to step and the weights, so one compiled solver serves a whole run and every gain set with the
same ``(N, h, integrator)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable

import casadi as ca
import numpy as np

from quad_psmc.core.model import QuadParams
from quad_psmc.core.state import ANGLES
from quad_psmc.controllers.ocp.dynamics import NU, NX, discrete_step, numpy_step

LAYOUTS = ('nlp', 'qp')
ANGLE_IDX = tuple(ANGLES)
ANGLE_LIM = (math.pi / 2, math.pi / 2, math.pi)


@dataclass
class OCPCosts:
    """``stage_cost(x_k, u_k, p_k, glob)`` (k < N) and ``terminal_cost(x_N, p_N, glob, e)`` build SX
    from the stage parameters ``p_k`` (``n_stage`` each) and the global ones (``n_glob``);
    ``terminal_ineq(x_N, p_N, glob, e) -> (c, lb, ub)`` adds rows on the last state, with ``n_slack``
    variables ``e >= 0`` (soft constraints)."""

    stage_cost: Callable
    terminal_cost: Callable
    n_stage: int
    n_glob: int
    terminal_ineq: Callable | None = None
    n_slack: int = 0


class ShootingOCP:
    """Direct multiple shooting over N stages of step h with parametric costs (see the module)."""

    def __init__(self, name: str, params: QuadParams, N: int, h: float, integrator: str, costs: OCPCosts,
                 layout: str = 'nlp'):
        if layout not in LAYOUTS:
            raise ValueError(f"unknown layout '{layout}'; allowed: {list(LAYOUTS)}")
        self.name, self.p, self.N, self.h, self.integrator = name, params, int(N), float(h), integrator
        self.costs, self.layout, self.n_slack = costs, layout, costs.n_slack
        self.F = discrete_step(params, h, integrator)
        self.nv = NX * (self.N + 1) + NU * self.N + self.n_slack
        self.np_ = NX + costs.n_stage * (self.N + 1) + costs.n_glob
        self._index()
        self._build()
        self.lbx, self.ubx = self._bounds()

    # -- layout --------------------------------------------------------------------------------------
    def _index(self) -> None:
        N, ns = self.N, self.n_slack
        starts = np.arange(N + 1) * (NX + NU)
        if self.layout == 'qp':
            starts[N] += ns          # e sits between u_{N-1} and x_N
            e0 = N * (NX + NU)
        else:
            e0 = NX * (N + 1) + NU * N
        self.xi = starts[:, None] + np.arange(NX)
        self.ui = starts[:N, None] + NX + np.arange(NU)
        self.ei = e0 + np.arange(ns)

    def stage_parameters(self, P):
        """(x0, [p_0 .. p_N], glob) views of the parameter vector ``P``."""
        ns = self.costs.n_stage
        pk = [P[NX + k * ns: NX + (k + 1) * ns] for k in range(self.N + 1)]
        return P[:NX], pk, P[NX + (self.N + 1) * ns:]

    def _build(self) -> None:
        N, c = self.N, self.costs
        P = ca.SX.sym('P', self.np_)
        x0p, pk, glob = self.stage_parameters(P)
        X = [ca.SX.sym(f'x{k}', NX) for k in range(N + 1)]
        U = [ca.SX.sym(f'u{k}', NU) for k in range(N)]
        E = ca.SX.sym('e', self.n_slack)
        J = sum(c.stage_cost(X[k], U[k], pk[k], glob) for k in range(N)) + c.terminal_cost(X[N], pk[N], glob, E)
        rows, eq = [], []
        for k in range(N):
            rows.append(X[k + 1] - self.F(X[k], U[k]))
            eq += [True] * NX
            if k == 0 and self.layout == 'nlp':
                rows.append(X[0] - x0p)
                eq += [True] * NX
        lbg, ubg = [0.0] * len(eq), [0.0] * len(eq)
        if c.terminal_ineq is not None:
            xN = X[N] if self.layout == 'nlp' else self.F(X[N - 1], U[N - 1])
            ci, lb, ub = c.terminal_ineq(xN, pk[N], glob, E)
            rows.append(ci)
            eq += [False] * ci.shape[0]
            lbg, ubg = lbg + list(lb), ubg + list(ub)
        blocks = [v for k in range(N) for v in (X[k], U[k])]
        blocks += [E, X[N]] if self.layout == 'qp' else [X[N], E]     # the order of _index
        self.w, self.J, self.g, self.P = ca.vertcat(*blocks), J, ca.vertcat(*rows), P
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
        self.ng, self.equality = len(eq), eq

    @property
    def nlp(self) -> dict:
        return {'x': self.w, 'f': self.J, 'g': self.g, 'p': self.P}

    def _bounds(self):
        lbx = np.full(self.nv, -np.inf)
        ubx = np.full(self.nv, np.inf)
        for k in range(1, self.N + 1):
            for i, lim in zip(ANGLE_IDX, ANGLE_LIM):
                lbx[self.xi[k, i]], ubx[self.xi[k, i]] = -lim, lim
        lbx[self.ui] = self.p.u_min
        ubx[self.ui] = self.p.u_max
        lbx[self.ei] = 0.0
        return lbx, ubx

    # -- numbers -------------------------------------------------------------------------------------
    def unpack(self, wv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Decision vector -> (X (N+1, 12), U (N, 4), slacks)."""
        wv = np.asarray(wv, dtype=float).ravel()
        return wv[self.xi], wv[self.ui], wv[self.ei]

    def pack(self, X, U, E=None) -> np.ndarray:
        wv = np.zeros(self.nv)
        wv[self.xi] = X
        wv[self.ui] = U
        if self.n_slack and E is not None:
            wv[self.ei] = E
        return wv

    def gaps(self, X, U) -> np.ndarray:
        """Shooting gaps ``x_{k+1} - F(x_k, u_k)`` evaluated independently in numpy, (N, 12)."""
        return np.stack([X[k + 1] - numpy_step(X[k], U[k], self.p, self.h, self.integrator)
                         for k in range(self.N)])


def shift_map(ocp: ShootingOCP, shift: float):
    """Gather indices and weights that move a solution ``shift`` stages on: ``w[ia] (1 - a) + w[ib] a``.

    States are interpolated linearly, inputs piecewise constant, the tail held, slacks kept.
    """
    N = ocp.N
    t = np.minimum(np.arange(N + 1) + shift, N)
    i0 = np.minimum(np.floor(t + 1e-9).astype(int), N)
    a = t - i0
    ia, ib, aw = np.arange(ocp.nv), np.arange(ocp.nv), np.zeros(ocp.nv)
    ia[ocp.xi], ib[ocp.xi], aw[ocp.xi] = ocp.xi[i0], ocp.xi[np.minimum(i0 + 1, N)], a[:, None]
    iu = ocp.ui[np.minimum(i0[:N], N - 1)]
    ia[ocp.ui], ib[ocp.ui] = iu, iu
    return ia, ib, aw

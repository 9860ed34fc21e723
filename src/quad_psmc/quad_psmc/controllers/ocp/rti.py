"""Real-time iteration (docs/mpc.md, "Real-time iteration"): SQP steps on the shooting problem, each a
QP in the step ``d`` of the decision vector, solved by a structure-exploiting QP solver::

    min_d  1/2 d' H d + grad J(w)' d
    s.t.   lbg - g(w) <= dg/dw(w) d <= ubg - g(w),   lbx - w <= d <= ubx - w,   d_x0 = x0 - w_x0

``H`` is the Hessian of the cost alone (Gauss-Newton: both costs are quadratic in the states,
inputs and slacks, so this is their exact curvature; the dynamics' curvature is left out, which
keeps ``H`` positive semi-definite and independent of the multipliers). The QP data come from one
compiled function; HPIPM (Riccati-based interior point) solves the QP on the stage structure of the
'qp' layout. One iteration per control step from the shifted previous solution is the classical RTI;
without a warm start it iterates to convergence (``cold_iterations``, step below ``tol``).
"""
from __future__ import annotations

import time
from pathlib import Path

import casadi as ca
import numpy as np

from quad_psmc.controllers.ocp.cache import compile_and_load
from quad_psmc.controllers.ocp.dynamics import NU, NX
from quad_psmc.controllers.ocp.gains import RTI_QP_SOLVERS, RTIOptions
from quad_psmc.controllers.ocp.nlp import ShootingOCP, shift_map

_NONE = ca.DM()

def qp_data_function(ocp: ShootingOCP) -> ca.Function:
    """``(w, P) -> (H, grad J, A, lba, uba, lbx, ubx, J, w_lin)``: the QP of one SQP step at
    ``w_lin``, which is ``w`` with its ``x_0`` (first in ``w``) replaced by the measured state
    ``P[:12]`` (so the step's ``x_0`` part is zero)."""
    w, J, g, P = ocp.w, ocp.J, ocp.g, ocp.P
    H = ca.hessian(J, w)[0]
    lbx = ca.vertcat(P[:NX] - w[:NX], ca.DM(ocp.lbx[NX:]) - w[NX:])
    ubx = ca.vertcat(P[:NX] - w[:NX], ca.DM(ocp.ubx[NX:]) - w[NX:])
    lba, uba = ca.DM(ocp.lbg) - g, ca.DM(ocp.ubg) - g
    at_w = ca.Function('at_w', [w, P], [H, ca.gradient(J, w), ca.jacobian(g, w), lba, uba, lbx, ubx, J])
    w_in = ca.SX.sym('w', ocp.nv)
    w_lin = ca.vertcat(P[:NX], w_in[NX:])
    return ca.Function(f'{ocp.name}_qp', [w_in, P], [*at_w(w_lin, P), w_lin])


def hpipm_structure(ocp: ShootingOCP) -> dict:
    """Stage dimensions of the 'qp' layout: slacks with the last input, terminal rows on stage N-1."""
    N, ns = ocp.N, ocp.n_slack
    n_term = ocp.ng - NX * N
    nu = [NU] * N + [0]
    nu[N - 1] += ns
    ng = [0] * (N + 1)
    ng[N - 1] = n_term
    return {'N': N, 'nx': [NX] * (N + 1), 'nu': nu, 'ng': ng}


def qp_options(qp: str, ocp: ShootingOCP) -> dict:
    opts = {'error_on_fail': False}
    if qp == 'hpipm':
        opts.update(hpipm_structure(ocp))
        # speed_abs: no residuals computed, exit once the barrier parameter is below res_m_max
        # (3-6 IPM iterations here). Its default (1e-8) leaves active bounds' barrier bias in u
        # (1.6e-5 N m seen); 1e-10 reaches the optimum to < 1e-8 at the same speed. Infinite bounds
        # as +-1e6 (at 1e8 the residual-based modes never converge).
        opts.update(inf=1e6, hpipm={'mode': 'speed_abs', 'res_m_max': 1e-10, 'iter_max': 50})
    elif qp == 'osqp':
        opts['osqp'] = {'verbose': False, 'eps_abs': 1e-9, 'eps_rel': 1e-9, 'max_iter': 20000, 'polish': True}
    else:   # qrqp: CasADi's own active-set solver
        opts.update({'print_iter': False, 'print_header': False, 'print_info': False})
    return opts


class RTISolver:
    """SQP iterations on ``ocp`` (layout 'qp'); ``companions`` are compiled into the same library."""

    name = 'rti'

    def __init__(self, ocp: ShootingOCP, options: RTIOptions, compile: bool = True, cache: Path | None = None,
                 companions=()):
        if options.qp not in RTI_QP_SOLVERS:
            raise ValueError(f"unknown QP solver '{options.qp}'; allowed: {list(RTI_QP_SOLVERS)}")
        if ocp.layout != 'qp':
            raise ValueError("the real-time iteration needs the 'qp' layout")
        self.ocp, self.options = ocp, options
        self._last, self._shift = None, {}        # last solution (CasADi), shift matrices by shift
        self.compiled, self.cache_hit, self.library = False, False, None
        t0 = time.perf_counter()
        qpdata = qp_data_function(ocp)
        H, A = qpdata.sparsity_out(0), qpdata.sparsity_out(2)
        self.qp = ca.conic(f'{ocp.name}_{options.qp}', options.qp, {'h': H, 'a': A}, qp_options(options.qp, ocp))
        self.qpdata, self.functions = qpdata, {f.name(): f for f in companions}
        if compile:
            self._compile(cache, [qpdata] + list(companions))
        self.build_time_s = time.perf_counter() - t0

    def _compile(self, cache, functions) -> None:
        names = [f.name() for f in functions]
        meta = {'N': self.ocp.N, 'h': self.ocp.h, 'integrator': self.ocp.integrator, 'params': self.ocp.p.__dict__}
        built = compile_and_load(self.ocp.name, 'rti', functions, meta,
                                 lambda lib: {n: ca.external(n, str(lib)) for n in names}, cache)
        if built is not None:
            self.qpdata = built.loaded.pop(names[0])
            self.functions = built.loaded
            self.compiled, self.cache_hit, self.library = True, built.cache_hit, built.path

    def iterate(self, P: ca.DM, w: ca.DM):
        """One SQP step at ``w``: (new w, step d, QP ok, QP iterations, cost at ``w``); DMs in and out
        (no numpy conversion inside the iteration loop). A failed QP's step is not taken."""
        H, g, A, lba, uba, lbx, ubx, J, w_lin = self.qpdata.call([w, P])
        res = self.qp.call([H, g, A, lba, uba, lbx, ubx, _NONE, _NONE, _NONE, _NONE, _NONE])
        stats = self.qp.stats()
        ok = bool(stats.get('success', False))
        return (w_lin + res[0] if ok else w_lin), res[0], ok, int(stats.get('iter_count', 0)), float(J)

    def solve(self, pvec, w0, lam_x0=None, lam_g0=None, cold: bool = False) -> dict:
        """``options.iterations`` SQP steps (``cold_iterations`` at most when ``cold``; more while
        ``time_s`` allows), stopping early once a step is below ``tol``. Same keys as the NLP solve,
        plus 'qp_iterations' (summed) and 'step' (|d|_inf of the last step, None when one fixed
        iteration made it not needed). The QP needs no duals: ``lam_x0``, ``lam_g0`` are ignored."""
        opt = self.options
        budget = opt.cold_iterations if cold else opt.iterations
        t0 = time.perf_counter()
        P, w = ca.DM(pvec), (w0 if isinstance(w0, ca.DM) else ca.DM(w0))
        it, qp_it, step = 0, 0, None
        while True:
            w, d, ok, n_qp, f = self.iterate(P, w)
            it, qp_it = it + 1, qp_it + n_qp
            more = ok and (it < budget or self._time_for_another(t0, it, cold))
            if not more:
                break
            step = max(map(abs, d.nonzeros()))
            if step <= opt.tol:
                break
        status = 'Solve_Succeeded' if ok else f'{opt.qp}_failed'
        self._last = w
        return {'x': np.fromiter(w.nonzeros(), float, self.ocp.nv), 'f': f, 'ok': ok, 'status': status,
                'iterations': it, 'qp_iterations': qp_it, 'step': step, 'time_s': time.perf_counter() - t0}

    def shifted_guess(self, shift: float) -> ca.DM:
        """The last solution moved ``shift`` stages on (``nlp.shift_map``) as a CasADi matrix: the
        warm start without a numpy round trip. Its ``x_0`` is replaced by the measurement in the QP."""
        key = round(shift, 9)
        M = self._shift.get(key)
        if M is None:
            ia, ib, aw = shift_map(self.ocp, shift)
            rows = np.arange(self.ocp.nv)
            two = (aw != 0) & (ib != ia)
            r = np.concatenate([rows, rows[two]])
            c = np.concatenate([ia, ib[two]])
            v = np.concatenate([1 - aw, aw[two]])
            M = ca.DM.triplet(r.tolist(), c.tolist(), v.tolist(), self.ocp.nv, self.ocp.nv)
            w = ca.SX.sym('w', self.ocp.nv)
            M = self._shift[key] = ca.Function('shift', [w], [ca.mtimes(M, w)])   # faster than DM mtimes
        return M.call([self._last])[0]

    def _time_for_another(self, t0: float, it: int, cold: bool) -> bool:
        opt = self.options
        if cold or opt.time_s <= 0 or it >= opt.cold_iterations:
            return False
        elapsed = time.perf_counter() - t0
        return elapsed * (it + 1) / it <= opt.time_s

    # -- the problem's numbers ------------------------------------------------------------------------
    def unpack(self, wv):
        return self.ocp.unpack(wv)

    def gaps(self, X, U):
        return self.ocp.gaps(X, U)

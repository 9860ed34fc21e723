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

import math
import time
from pathlib import Path

import casadi as ca
import numpy as np

from quad_psmc.controllers.ocp.hpipm import NativeRTI, available, driver_source, link_flags, stage_data_function
from quad_psmc.controllers.ocp.cache import compile_and_load, fresh_copy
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


def qp_options(qp: str, ocp: ShootingOCP, robust: bool = False) -> dict:
    """Options of the QP solver ``qp``; ``robust``: HPIPM's residual-based robust mode, the retry of
    a QP the fast mode did not solve."""
    opts = {'error_on_fail': False}
    if qp == 'hpipm':
        opts.update(hpipm_structure(ocp))
        # speed_abs: no residuals computed, exit once the barrier parameter is below res_m_max
        # (3-6 IPM iterations here). Its default (1e-8) leaves active bounds' barrier bias in u
        # (1.6e-5 N m seen); 1e-10 reaches the optimum to < 1e-8 at the same speed. Infinite bounds
        # as +-1e6 (at 1e8 the residual-based modes never converge). On a rare QP speed_abs never
        # gets the barrier that low (case 1's start, PSMC: 1 QP in 800); 'robust' solves it (12 its).
        mode = {'mode': 'robust'} if robust else {'mode': 'speed_abs', 'res_m_max': 1e-10}
        opts.update(inf=1e6, hpipm=dict(mode, iter_max=50))
    elif qp == 'osqp':
        opts['osqp'] = {'verbose': False, 'eps_abs': 1e-9, 'eps_rel': 1e-9, 'max_iter': 20000, 'polish': True}
    else:   # qrqp: CasADi's own active-set solver
        opts.update({'print_iter': False, 'print_header': False, 'print_info': False})
    return opts


class RTISolver:
    """SQP iterations on ``ocp`` (layout 'qp'); ``companions`` are compiled into the same library.

    ``rti_qp: hpipm`` (compiled): the whole solve is one C call (``NativeRTI``); otherwise
    (``hpipm_casadi``, ``osqp``, ``qrqp``, or nothing compiled) the iterations run here on CasADi's
    QP interface (``iterate``)."""

    solver_name = 'rti'

    def __init__(self, ocp: ShootingOCP, options: RTIOptions, compile: bool = True, cache: Path | None = None,
                 companions=()):
        if options.qp not in RTI_QP_SOLVERS:
            raise ValueError(f"unknown QP solver '{options.qp}'; allowed: {list(RTI_QP_SOLVERS)}")
        if ocp.layout != 'qp':
            raise ValueError("the real-time iteration needs the 'qp' layout")
        self.ocp, self.options = ocp, options
        self.name, self.N, self.h, self.integrator = ocp.name, ocp.N, ocp.h, ocp.integrator
        self.plugin = 'hpipm' if options.qp.startswith('hpipm') else options.qp
        self._last, self._shift = None, {}        # last solution, shift (matrices or gather maps) by shift
        self.compiled, self.cache_hit, self.library, self.native = False, False, None, None
        self.qp_retries = 0           # QPs the fast mode failed and the robust retry solved
        self.functions = {f.name(): f for f in companions}
        t0 = time.perf_counter()
        if options.qp == 'hpipm' and compile and available():
            self._build_native(cache, list(companions))
        if self.native is None:
            self._build_casadi(compile, cache, list(companions))
        self.build_time_s = time.perf_counter() - t0

    def _meta(self) -> dict:
        return {'N': self.ocp.N, 'h': self.ocp.h, 'integrator': self.ocp.integrator, 'params': self.ocp.p.__dict__}

    def _build_native(self, cache, companions) -> None:
        ocp = self.ocp
        fn = f'{ocp.name}_stage'
        stage, layout = stage_data_function(ocp, fn)
        names = [f.name() for f in companions]

        def load(lib):
            return (NativeRTI(str(lib), fn, layout, ocp.nv, ocp.np_),
                    {n: ca.external(n, str(lib)) for n in names})
        built = compile_and_load(ocp.name, 'rti_hpipm', [stage] + companions, self._meta(), load, cache,
                                 extra_source=driver_source(fn), link=link_flags())
        if built is not None:
            self.native, self.functions = built.loaded
            self.compiled, self.cache_hit, self.library = True, built.cache_hit, built.path

    def _build_casadi(self, compile: bool, cache, companions) -> None:
        ocp, qp = self.ocp, self.plugin
        qpdata = qp_data_function(ocp)
        H, A = qpdata.sparsity_out(0), qpdata.sparsity_out(2)
        self.qp = ca.conic(f'{ocp.name}_{qp}', qp, {'h': H, 'a': A}, qp_options(qp, ocp))
        self.qp_retry = None if qp != 'hpipm' else ca.conic(
            f'{ocp.name}_{qp}_robust', qp, {'h': H, 'a': A}, qp_options(qp, ocp, robust=True))
        self.qpdata = qpdata
        if compile:
            self._compile(cache, [qpdata] + companions)

    def _compile(self, cache, functions) -> None:
        names = [f.name() for f in functions]
        built = compile_and_load(self.ocp.name, 'rti', functions, self._meta(),
                                 lambda lib: {n: ca.external(n, str(lib)) for n in names}, cache)
        if built is not None:
            self.qpdata = built.loaded.pop(names[0])
            self.functions = built.loaded
            self.compiled, self.cache_hit, self.library = True, built.cache_hit, built.path

    def iterate(self, P: ca.DM, w: ca.DM):
        """One SQP step at ``w``: (new w, step d, QP ok, QP iterations, cost at ``w``); DMs in and out
        (no numpy conversion inside the iteration loop). A failed QP's step is not taken."""
        H, g, A, lba, uba, lbx, ubx, J, w_lin = self.qpdata.call([w, P])
        args = [H, g, A, lba, uba, lbx, ubx, _NONE, _NONE, _NONE, _NONE, _NONE]
        res = self.qp.call(args)
        stats = self.qp.stats()
        ok, n = bool(stats.get('success', False)), int(stats.get('iter_count', 0))
        if not ok and self.qp_retry is not None:
            res = self.qp_retry.call(args)
            stats = self.qp_retry.stats()
            ok, n = bool(stats.get('success', False)), n + int(stats.get('iter_count', 0))
            self.qp_retries += ok
        return (w_lin + res[0] if ok else w_lin), res[0], ok, n, float(J)

    def solve(self, pvec, w0, lam_x0=None, lam_g0=None, cold: bool = False) -> dict:
        """``options.iterations`` SQP steps (``cold_iterations`` at most when ``cold``; more while
        ``time_s`` allows), stopping early once a step is below ``tol``. Same keys as the NLP solve,
        plus 'qp_iterations' (summed) and 'step' (|d|_inf of the last step, None when one fixed
        iteration made it not needed). The QP needs no duals: ``lam_x0``, ``lam_g0`` are ignored."""
        if self.native is not None:
            return self._solve_native(pvec, w0, cold)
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
        status = 'Solve_Succeeded' if ok else f'{self.plugin}_failed'
        self._last = w
        return {'x': np.fromiter(w.nonzeros(), float, self.ocp.nv), 'f': f, 'ok': ok, 'status': status,
                'iterations': it, 'qp_iterations': qp_it, 'step': step, 'time_s': time.perf_counter() - t0}

    def _solve_native(self, pvec, w0, cold: bool) -> dict:
        n, opt = self.native, self.options
        if pvec is not n.P:      # the controller's reference function writes n.P itself
            np.copyto(n.P, pvec)
        if w0 is not n.w:        # shifted_guess writes n.w itself
            np.copyto(n.w, w0)
        info = n.solve(opt.cold_iterations if cold else opt.iterations, cold, opt.cold_iterations, opt.tol,
                       opt.time_s)
        ok = bool(info['ok'])
        self.qp_retries += int(info['retries'])
        self._last = w = n.w.copy()
        step = None if math.isnan(info['step']) else info['step']
        return {'x': w, 'f': info['cost'], 'ok': ok, 'status': 'Solve_Succeeded' if ok else f'{self.plugin}_failed',
                'iterations': int(info['iterations']), 'qp_iterations': int(info['qp_iterations']),
                'qp_unconstrained': int(info['unconstrained']), 'step': step, 'time_s': info['time_s']}

    def shifted_guess(self, shift: float):
        """The last solution moved ``shift`` stages on (``nlp.shift_map``), on the solver's own kind of
        array (numpy for the native path, a CasADi matrix otherwise: no conversion). Its ``x_0`` is
        replaced by the measurement in the QP."""
        key = round(shift, 9)
        M = self._shift.get(key)
        if M is None:
            ia, ib, aw = shift_map(self.ocp, shift)
            M = self._shift[key] = (NativeRTI.shift_map_arrays(ia, ib, aw) if self.native is not None
                                    else self._shift_function(ia, ib, aw))
        if self.native is not None:
            return self.native.shifted(M)
        return M.call([self._last])[0]

    def clone(self, options: RTIOptions) -> RTISolver:
        """A solver of the same problem on the same compiled code, with its own state (last solution,
        QP workspace, counters) and ``options`` (their QP solver must be this one's)."""
        if options.qp != self.options.qp:
            raise ValueError(f"a clone keeps the QP solver '{self.options.qp}', not '{options.qp}'")
        t0 = time.perf_counter()
        c = fresh_copy(self)
        c.options, c._last, c._shift, c.qp_retries = options, None, {}, 0
        if self.native is not None:
            c.native = self.native.clone()
        c.build_time_s = time.perf_counter() - t0
        return c

    @property
    def param_buffer(self) -> np.ndarray | None:
        """The array the solver reads the parameter vector from (the native path), or None."""
        return None if self.native is None else self.native.P

    def _shift_function(self, ia, ib, aw) -> ca.Function:
        rows = np.arange(self.ocp.nv)
        two = (aw != 0) & (ib != ia)
        r = np.concatenate([rows, rows[two]])
        c = np.concatenate([ia, ib[two]])
        v = np.concatenate([1 - aw, aw[two]])
        M = ca.DM.triplet(r.tolist(), c.tolist(), v.tolist(), self.ocp.nv, self.ocp.nv)
        w = ca.SX.sym('w', self.ocp.nv)
        return ca.Function('shift', [w], [ca.mtimes(M, w)])   # faster than DM mtimes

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

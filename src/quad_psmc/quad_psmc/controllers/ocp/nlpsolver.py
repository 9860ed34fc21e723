"""The converged solvers of the shooting NLP: FATROP (structure-exploiting interior point) and IPOPT
(warm started, or as in the paper), on compiled code from the cache (docs/mpc.md, "Solvers")."""
from __future__ import annotations

import time
from pathlib import Path

import casadi as ca

from quad_psmc.controllers.ocp.cache import compile_and_load, fresh_copy
from quad_psmc.controllers.ocp.gains import NLP_SOLVERS
from quad_psmc.controllers.ocp.nlp import ShootingOCP

NLP_FUNCTIONS = ('nlp_f', 'nlp_g', 'nlp_grad_f', 'nlp_grad', 'nlp_jac_g', 'nlp_hess_l')


class NLPSolver:
    """One NLP solver on ``ocp`` (layout 'nlp'); ``companions`` are extra CasADi functions compiled
    into the same library (the controller's reference function), available as ``functions[name]``."""

    #: only the real-time iteration shifts its last solution on its own matrices (RTISolver)
    shifted_guess = None

    def __init__(self, ocp: ShootingOCP, solver: str, tol: float = 1e-7, max_iter: int = 100,
                 mu_init: float = 0.1, compile: bool = True, cache: Path | None = None, companions=()):
        if solver not in NLP_SOLVERS:
            raise ValueError(f"unknown solver '{solver}'; allowed: {list(NLP_SOLVERS)}")
        if ocp.layout != 'nlp':
            raise ValueError("the NLP solvers need the 'nlp' layout")
        self.ocp, self.solver_name = ocp, solver
        self.name, self.N, self.h, self.integrator = ocp.name, ocp.N, ocp.h, ocp.integrator
        self.tol, self.max_iter, self.mu_init = float(tol), int(max_iter), float(mu_init)
        self.duals = solver == 'ipopt'     # only warm IPOPT takes a dual warm start
        self.functions = {f.name(): f for f in companions}
        self.compiled, self.cache_hit, self.library = False, False, None
        t0 = time.perf_counter()
        self.solver = self._make(compile, cache, companions)
        self._constants()
        self.build_time_s = time.perf_counter() - t0

    @property
    def plugin(self) -> str:
        return 'fatrop' if self.solver_name == 'fatrop' else 'ipopt'

    def _options(self) -> dict:
        # lam_p (sensitivities w.r.t. the parameters) is not needed and costs an extra evaluation
        opts = {'print_time': False, 'error_on_fail': False, 'calc_lam_p': False}
        if self.solver_name == 'fatrop':
            opts.update({'structure_detection': 'auto', 'equality': self.ocp.equality,
                         'fatrop': {'print_level': 0, 'tol': self.tol, 'max_iter': self.max_iter,
                                    'mu_init': self.mu_init}})
        elif self.solver_name == 'ipopt':
            opts['ipopt'] = {'print_level': 0, 'sb': 'yes', 'tol': self.tol, 'max_iter': self.max_iter,
                             'warm_start_init_point': 'yes', 'mu_init': self.mu_init,
                             'warm_start_bound_push': 1e-6, 'warm_start_mult_bound_push': 1e-6,
                             'warm_start_slack_bound_push': 1e-6}
        else:  # ipopt_paper: the paper's IPOPT (tol 1e-6, up to 2000 iterations), default init
            opts['ipopt'] = {'print_level': 0, 'sb': 'yes', 'tol': 1e-6, 'max_iter': 2000}
        return opts

    def _make(self, compile: bool, cache, companions):
        ocp, plugin, opts = self.ocp, self.plugin, self._options()
        sym = ca.nlpsol(ocp.name, plugin, ocp.nlp, dict(opts, expand=True))
        if not compile:
            return sym
        functions = [sym.oracle()] + [sym.get_function(f) for f in NLP_FUNCTIONS if sym.has_function(f)]
        names = [f.name() for f in companions]

        def load(lib):
            return (ca.nlpsol(ocp.name, plugin, str(lib), opts), {n: ca.external(n, str(lib)) for n in names})
        meta = {'N': ocp.N, 'h': ocp.h, 'integrator': ocp.integrator, 'params': ocp.p.__dict__}
        built = compile_and_load(ocp.name, plugin, functions + list(companions), meta, load, cache)
        if built is None:
            return sym
        solver, self.functions = built.loaded
        self.compiled, self.cache_hit, self.library = True, built.cache_hit, built.path
        return solver

    def _constants(self) -> None:
        """The call's constant arguments as CasADi matrices once (a numpy argument costs a conversion
        per call)."""
        ocp = self.ocp
        self._bounds = [ca.DM(v) for v in (ocp.lbx, ocp.ubx, ocp.lbg, ocp.ubg)]
        self._zx, self._zg = ca.DM.zeros(ocp.nv), ca.DM.zeros(ocp.ng)

    def clone(self, options=None) -> NLPSolver:
        """The same solver for another controller (it keeps no state between calls); ``options``:
        unused (the NLP solver's options are part of its compiled code)."""
        return fresh_copy(self)

    @property
    def param_buffer(self):
        """None: the parameter vector is passed to each call."""
        return None

    def solve(self, pvec, w0, lam_x0=None, lam_g0=None, cold: bool = False) -> dict:
        """One NLP solve: 'x', 'f', 'ok', 'status', 'iterations', 'time_s' (and 'lam_x', 'lam_g' for
        warm IPOPT). ``cold`` (no warm start) changes nothing here."""
        args = [w0, pvec, *self._bounds, self._zx if lam_x0 is None else lam_x0,
                self._zg if lam_g0 is None else lam_g0]
        t0 = time.perf_counter()
        res = self.solver.call(args)
        dt = time.perf_counter() - t0
        stats = self.solver.stats()
        ok, status = self.status(stats)
        out = {'x': res[0].full().ravel(), 'f': float(res[1]), 'ok': ok, 'status': status,
               'iterations': int(stats.get('iter_count', 0)), 'time_s': dt}
        if self.duals:
            out['lam_x'] = res[3].full().ravel()
            out['lam_g'] = res[4].full().ravel()
        return out

    def status(self, stats: dict) -> tuple[bool, str]:
        """(success, status string) from CasADi's solver stats."""
        ok = bool(stats.get('success', False))
        if self.solver_name == 'fatrop':
            return ok, 'Solve_Succeeded' if ok else f"fatrop_return_flag_{stats.get('return_status', '?')}"
        return ok, str(stats.get('return_status', 'unknown'))

    # -- the problem's numbers ------------------------------------------------------------------------
    def unpack(self, wv):
        return self.ocp.unpack(wv)

    def gaps(self, X, U):
        return self.ocp.gaps(X, U)

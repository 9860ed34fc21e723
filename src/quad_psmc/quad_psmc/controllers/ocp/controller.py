"""The receding-horizon controller shared by NMPC and PSMC: gains, the compiled reference function,
the solver (real-time iteration or a converged NLP solver), the shifted warm start, the fallback chain
and the per-step bookkeeping (docs/mpc.md)."""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import astuple

import casadi as ca
import numpy as np

from quad_psmc.core.cache import cache_dir, find_compiler
from quad_psmc.core.model import QuadParams
from quad_psmc.core.reference import Preview
from quad_psmc.core.state import PSI
from quad_psmc.controllers.base import ControlOutput, Controller
from quad_psmc.controllers.ocp.buffers import BoundFunction
from quad_psmc.controllers.ocp.dynamics import NU, NX
from quad_psmc.controllers.ocp.fallback import FallbackChain
from quad_psmc.controllers.ocp.gains import COMMON_DEFAULTS, parse_common
from quad_psmc.controllers.ocp.nlp import OCPCosts, ShootingOCP, shift_map
from quad_psmc.controllers.ocp.nlpsolver import NLPSolver
from quad_psmc.controllers.ocp.flatness import PreviewSX, canonical_euler, horizon_reference_sx
from quad_psmc.controllers.ocp.rti import RTISolver


#: the solvers built in this process, by ``PredictiveController._solver_key``: a controller of a
#: problem built before (another gain set of the same structure, the same run again) gets a clone
#: that shares the compiled code and has its own state (warm start, QP workspace)
_SOLVERS: OrderedDict = OrderedDict()
SOLVER_CACHE_SIZE = 16


def clear_solver_cache() -> None:
    """Forget the solvers built in this process: the next controller builds (or loads) its own."""
    _SOLVERS.clear()


def _finite(sol: dict) -> bool:
    """Whether the solution and its multipliers (where the solver gives them) are finite."""
    for key in ('x', 'lam_x', 'lam_g'):
        if key in sol and not math.isfinite(float(np.sum(sol[key]))):
            return False
    return True


class PredictiveController(Controller):
    """Receding-horizon controller on a ``ShootingOCP``; subclasses define the costs.

    Subclasses set ``name``, ``gain_defaults`` (``COMMON_DEFAULTS`` plus their own keys) and
    implement ``_parse_specific(g)``, ``_costs()``,
    ``_settings()`` (their numeric reference options and weights) and
    ``_stages_sx(x0, r, u_ref, settings) -> (stage parameters (N+1, n_stage), glob, extra outputs)``;
    stage parameters start with ``[r_k (12), u_ref_k (4)]``. Optional: ``_extras_info(extras)`` (the
    extra outputs as one array) and ``_post(info, sol)``. What ``_costs`` and ``_stages_sx`` build must
    not depend on the gains' values (they come in as parameters): the compiled solver of one gain set
    serves every other of the same structure in the process (``_solver_key``).
    """

    name = 'predictive'
    needs_domain = True   # never handed a tumbling vehicle (core/step.py's rescue flies it)
    gain_defaults = {**COMMON_DEFAULTS, 'integrator': 'rk4'}   # a subclass states its own

    def __init__(self, params: QuadParams, dt: float, gains: dict):
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be > 0, got {dt}')
        super().__init__(params, dt, gains)
        g = self.gains
        c = parse_common(g, dt)
        self.common = c
        self.solver_name, self.N, self.h, self.integrator, self.R = c.solver, c.N, c.h, c.integrator, c.R
        self.tol, self.max_iter, self.mu_init, self.budget_s = c.tol, c.max_iter, c.mu_init, c.budget_s
        self.force_failure_every, self.att_mode, self.rate_mode = c.force_failure_every, c.att_mode, c.rate_mode
        self.compile, self.rti = c.compile, c.rti
        self._parse_specific(g)
        self.fallback = FallbackChain(params, dt, self.h, self.N, c.fallback_dsmc)
        self.ocp: NLPSolver | RTISolver | None = None
        self._settings_vec = np.concatenate([[float(self.att_mode == 'flatness'), float(self.rate_mode == 'diff')],
                                             self._settings()])
        self._u_min, self._u_max = params.u_min, params.u_max
        self._shift_maps = {}
        self._forced_pending = 0
        self.reset()

    # -- interface -----------------------------------------------------------------------------------
    @property
    def horizon(self) -> int:  # preview rows needed beyond row 0
        return self.N

    @property
    def preview_step(self) -> float:
        """Sampling step (s) of the Preview this controller expects (its prediction step)."""
        return self.h

    def reset(self) -> None:
        self._k = 0
        self._plan = None          # (k_plan, X, U) of the last good solve
        self._warm = None          # (w, lam_x, lam_g, k) from the last finite solve
        self.fallbacks_total = 0
        self.failures_total = 0
        self.fallback.reset()

    def warmup(self) -> None:
        """Build or load the compiled solver and solve one hover problem; then reset."""
        self._ensure_ocp()
        n = self.N + 1
        z = np.zeros((n, 3))
        self.compute(np.zeros(NX), Preview(self.h * np.arange(n), z, z, z, np.zeros(n), np.zeros(n)))
        self.reset()

    def force_failure(self, n: int = 1) -> None:
        """Test hook: the next ``n`` solves are treated as failed (the solver is not run)."""
        self._forced_pending += int(n)

    @property
    def last_plan(self):
        """(X (N+1, 12), U (N, 4)) of the last good solve, or None."""
        return None if self._plan is None else (self._plan[1], self._plan[2])

    # -- building ------------------------------------------------------------------------------------
    @property
    def problem_name(self) -> str:
        return f'{self.name}_N{self.N}_h{self.h * 1e3:g}ms_{self.integrator}'.replace('.', 'p')

    def _solver_key(self) -> tuple:
        """Everything the solver's compiled code depends on: the law, the problem's structure, Table 1,
        the solver and its built-in options. Not the gains' values: they are parameters."""
        options = (self.rti.qp,) if self.solver_name == 'rti' else (self.tol, self.max_iter, self.mu_init)
        return (type(self).__module__, type(self).__qualname__, self.problem_name, astuple(self.p), self.solver_name,
                options, self.compile, str(cache_dir()), find_compiler())

    def _build_solver(self):
        rti = self.solver_name == 'rti'
        ocp = ShootingOCP(self.problem_name, self.p, self.N, self.h, self.integrator, self._costs(),
                          layout='qp' if rti else 'nlp')
        ref_fn = self._reference_function(ocp)
        if rti:
            return RTISolver(ocp, self.rti, self.compile, companions=[ref_fn])
        return NLPSolver(ocp, self.solver_name, self.tol, self.max_iter, self.mu_init, self.compile,
                         companions=[ref_fn])

    def _ensure_ocp(self):
        if self.ocp is None:
            key = self._solver_key()
            shared = _SOLVERS.get(key)
            if shared is None:
                solver = _SOLVERS[key] = self._build_solver()
                while len(_SOLVERS) > SOLVER_CACHE_SIZE:
                    _SOLVERS.popitem(last=False)
            else:
                _SOLVERS.move_to_end(key)
                solver = shared.clone(self.rti if self.solver_name == 'rti' else None)
            self._bind_reference(solver.functions[f'{solver.ocp.name}_reference'], solver.param_buffer)
            self._u_ref_idx = NX + np.arange(self.N)[:, None] * solver.ocp.costs.n_stage + NX + np.arange(NU)
            self.ocp = solver
        return self.ocp

    def _reference_function(self, ocp: ShootingOCP) -> ca.Function:
        """``(v, settings) -> (P, aux)``: the OCP's parameter vector from ``v = [canonical state,
        packed preview]`` in one compiled call; ``aux = [attitude_ref (3), extras...]``."""
        n = self.N + 1
        v, s = ca.SX.sym('v', NX + PreviewSX.size(n)), ca.SX.sym('settings', self._settings_vec.size)
        x0, ref = v[:NX], PreviewSX.from_vector(v[NX:], n)
        r, u_ref, att0 = horizon_reference_sx(ref, x0[PSI], self.h, self.p, s[0], s[1])
        stages, glob, extras = self._stages_sx(x0, r, u_ref, s[2:])
        P = ca.vertcat(x0, ca.vec(stages.T), glob)
        if P.shape[0] != ocp.np_:
            raise RuntimeError(f'{self.name}: {P.shape[0]} parameters built for an OCP of {ocp.np_}')
        return ca.Function(f'{ocp.name}_reference', [v, s], [P, ca.vertcat(att0, *extras)])

    def _bind_reference(self, fn: ca.Function, params: np.ndarray | None = None) -> None:
        """Bind the reference function's buffers; ``params``: the array its parameter vector goes to."""
        self._ref = BoundFunction(fn, outputs=[params])
        np.copyto(self._ref.args[1], self._settings_vec)
        buf = self._ref.args[0]
        self._in_x0, self._in_rows = buf[:NX], PreviewSX.views(buf[NX:], self.N + 1)
        self._P, self._aux = self._ref.res

    # -- one step ------------------------------------------------------------------------------------
    def _inputs(self, x, ref: Preview) -> np.ndarray:
        """The checked canonical state, written with the preview's first N+1 rows into the reference
        function's input buffer. Errors as ``_check_preview`` (one reduction on the common path)."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size != NX or not math.isfinite(x.sum()):
            raise ValueError(f'{self.name}: state must be 12 finite values')
        n = self.N + 1
        if len(ref) < n or abs(float(ref.t[1] - ref.t[0]) - self.h) > 1e-6:
            self._check_preview(ref)
        x0 = canonical_euler(x)   # angles in the boxes' branch; the yaw reference follows (short way)
        self._in_x0[:] = x0
        for view, a in zip(self._in_rows, (ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate)):
            view[...] = a[:n]
        if not math.isfinite(self._ref.args[0].sum() + ref.t.sum()) or (len(ref) > n and not ref.is_finite()):
            raise ValueError(f'{self.name}: preview contains non-finite values')
        return x0

    def _check_preview(self, ref: Preview) -> None:
        """The preview's checks in their order: finite, N+1 rows, spacing ``preview_step``."""
        if not ref.is_finite():
            raise ValueError(f'{self.name}: preview contains non-finite values')
        n = self.N + 1
        if len(ref) < n:
            raise ValueError(f'preview has {len(ref)} rows; this controller needs horizon + 1 = {n}')
        step = float(ref.t[1] - ref.t[0])
        if abs(step - self.h) > 1e-6:
            raise ValueError(f'preview sampled every {step:g} s; this controller needs preview_step = {self.h:g} s')

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        ocp = self._ensure_ocp()
        x0 = self._inputs(x, ref)
        P, aux = self._ref()
        info = {'solver': self.solver_name, 'fallback': None, 'iterations': 0, 'solve_time_s': 0.0}
        prev_plan = self._plan       # what a fallback shifts along (the plan known at the deadline)
        sol, reason, info['solver_status'] = self._solve(ocp, x0, P)
        if sol is not None:
            info.update(solve_time_s=sol['time_s'], iterations=sol['iterations'], cost=sol['f'])
        if reason is None:
            u = self._plan[2][0]
            self.fallback.solved()
        else:
            self.failures_total += 1
            self.fallbacks_total += 1
            u, info['fallback'] = self.fallback.command(prev_plan, self._k, x0, ref)
            info['failure_reason'] = reason
        # the optimiser's own first input (or the fallback's) before the eq. 28 clip: claim 5 is decided
        # on it, not on the clipped command (inside the box by construction)
        info['u_raw'] = np.array(u, dtype=float)
        u = np.minimum(np.maximum(u, self._u_min), self._u_max)
        info['fallbacks_total'] = self.fallbacks_total
        if aux.size > 3:
            info.update(self._extras_info(aux[3:].copy()))
        if sol is not None and reason in (None, 'over_budget'):
            self._post(info, sol)
        self._k += 1
        return ControlOutput(u=u, attitude_ref=aux[:3].copy(), info=info)

    def _solve(self, ocp, x0, P):
        """(solution or None, failure reason or None, status string) of this step's solve."""
        if self._forced_pending > 0 or (self.force_failure_every > 0
                                        and (self._k + 1) % self.force_failure_every == 0):
            self._forced_pending = max(0, self._forced_pending - 1)
            return None, 'forced', 'forced_failure'
        w0, lam_x0, lam_g0 = self._initial_guess(x0, P)
        try:
            sol = ocp.solve(P, w0, lam_x0=lam_x0, lam_g0=lam_g0, cold=self._warm is None)
        except Exception as exc:  # a solver exception must not take the command away
            return None, 'exception', f'exception: {str(exc).splitlines()[0][:120]}'
        if not _finite(sol):
            self._warm = None
            return sol, 'non_finite', 'non_finite'
        self._warm = (sol['x'], sol.get('lam_x'), sol.get('lam_g'), self._k)
        if not sol['ok']:
            return sol, 'solver_failed', sol['status']
        X, U, _ = ocp.unpack(sol['x'])
        self._plan = (self._k, X, U)
        if self.budget_s > 0 and sol['time_s'] > self.budget_s:
            # Late: at the deadline the vehicle got the fallback. The late plan is kept as warm start
            # and as the plan later fallbacks shift along.
            return sol, 'over_budget', sol['status'] + '+over_budget'
        return sol, None, sol['status']

    def _initial_guess(self, x0, P):
        """Shifted last solution (with its duals for warm IPOPT), or states held at x0 and u_ref."""
        ocp = self.ocp.ocp
        if self._warm is None:
            u_ref = P[self._u_ref_idx]
            return ocp.pack(np.tile(x0, (self.N + 1, 1)), np.clip(u_ref, self._u_min, self._u_max)), None, None
        w, lam_x, lam_g, k_prev = self._warm
        delta = self._k - k_prev
        shifted = self.ocp.shifted_guess     # RTI: the shift on its own matrices; None for an NLP solver
        if shifted is not None:
            return shifted(delta * self.dt / self.h), None, None
        m = self._shift_maps.get(delta)
        if m is None:
            m = self._shift_maps[delta] = shift_map(ocp, delta * self.dt / self.h)
        ia, ib, aw = m
        w0 = w[ia] * (1 - aw) + w[ib] * aw
        w0[:NX] = x0
        if self.solver_name == 'ipopt':
            return w0, lam_x, lam_g
        return w0, None, None

    # -- subclass API --------------------------------------------------------------------------------
    def _post(self, info: dict, sol: dict) -> None:
        """Subclass hook: add solution-dependent info."""

    def _extras_info(self, extras) -> dict:
        return {}

    def _parse_specific(self, g: dict) -> None:
        raise NotImplementedError

    def _costs(self) -> OCPCosts:
        raise NotImplementedError

    def _settings(self) -> np.ndarray:
        raise NotImplementedError

    def _stages_sx(self, x0, r, u_ref, settings):
        raise NotImplementedError

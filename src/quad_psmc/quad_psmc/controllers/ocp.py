"""Shared machinery of the predictive controllers (NMPC, PSMC): CasADi direct multiple shooting,
solver construction, an on-disk cache of the compiled NLP functions, the horizon reference
(flatness), warm starts and the never-without-a-command fallback chain.

Layout of the NLP (the order FATROP's ``structure_detection='auto'`` needs)::

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N, e]      e: optional terminal slacks
    g = [x_1 - F(x_0, u_0), x_0 - x0_meas,                        stage 0
         x_2 - F(x_1, u_1), ..., x_N - F(x_{N-1}, u_{N-1}),       gap-closing constraints
         c_N(x_N, e)]                                             terminal inequalities

Input box (eq. 28) and the angle box (``|phi|, |theta| <= pi/2``, ``psi in [-pi, pi]``) are simple
bounds on ``u_k`` and on ``x_1 .. x_N`` (``x_0`` is fixed by the measurement, eq. 21b). Everything
that changes from step to step (``x0``, references, ``u_ref``, ``s_ref``) and the weights are NLP
*parameters*, so one compiled solver serves a whole run and every gain set with the same
``(N, h, integrator)``.

Compiled code: the NLP's functions (``nlp_f, nlp_g, nlp_grad_f, nlp_jac_g, nlp_hess_l`` ...) are
generated as C by CasADi, compiled with the system C compiler into a shared library in the cache
directory (``$QUAD_PSMC_CACHE_DIR``, default ``~/.cache/quad_psmc``) whose file name is a hash of
the generated source, the solver plugin, the compiler flags and the CasADi version. A later process
that builds the same problem finds the library and loads it (no compiler run). Without a working
compiler the solver runs CasADi's virtual machine instead (same results, slower) after a warning.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shlex
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from quad_psmc.core.model import QuadParams, controller_model, wrap_angle
from quad_psmc.controllers.base import ControlOutput, Controller, Preview
from quad_psmc.core.reference import flatness_attitude

SOLVERS = ('fatrop', 'ipopt', 'ipopt_paper')
INTEGRATORS = ('rk4', 'euler')
ATT_RATE_REFS = ('diff', 'zero')
NX, NU = 12, 4
#: Compiler flags for the generated code. -O1: ~10 s compile for N = 15-20, and as fast at run
#: time as -O2/-O3 here (which take minutes on the unrolled Hessian).
CFLAGS = ('-O1', '-fPIC', '-shared')
_ANGLE_IDX = (6, 8, 10)
_ANGLE_LIM = (math.pi / 2, math.pi / 2, math.pi)


def cache_dir() -> Path:
    """Where compiled solvers live: ``$QUAD_PSMC_CACHE_DIR`` or ``~/.cache/quad_psmc``."""
    env = os.environ.get('QUAD_PSMC_CACHE_DIR')
    return Path(env).expanduser() if env else Path.home() / '.cache' / 'quad_psmc'


# ---------------------------------------------------------------------------------------------
# model and integrators
# ---------------------------------------------------------------------------------------------
def model_sx(x, u, p: QuadParams):
    """SPEC 3 (the controllers' model) as a CasADi expression; same as model.controller_model."""
    phi, theta, psi = x[6], x[8], x[10]
    cf, sf, ct, st = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    T = u[0]
    return ca.vertcat(
        x[1], (cf * st * cp + sf * sp) * T / p.m - p.kx / p.m * x[1],
        x[3], (cf * st * sp - sf * cp) * T / p.m - p.ky / p.m * x[3],
        x[5], cf * ct * T / p.m - p.g - p.kz / p.m * x[5],
        x[7], (p.Iy - p.Iz) / p.Ix * x[9] * x[11] + u[1] / p.Ix,
        x[9], (p.Iz - p.Ix) / p.Iy * x[7] * x[11] + u[2] / p.Iy,
        x[11], (p.Ix - p.Iy) / p.Iz * x[7] * x[9] + u[3] / p.Iz)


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


# ---------------------------------------------------------------------------------------------
# the multiple-shooting NLP and its solver
# ---------------------------------------------------------------------------------------------
class ShootingOCP:
    """Direct multiple shooting over N stages of step h with parametric costs.

    ``stage_cost(x_k, u_k, p_k, glob)`` (k = 0..N-1) and ``terminal_cost(x_N, p_N, glob, e)`` build
    SX expressions from the stage parameters ``p_k`` (``n_stage`` each) and the global parameters
    ``glob`` (``n_glob``). ``terminal_ineq(x_N, p_N, glob, e) -> (c, lb, ub)`` adds inequality rows on
    the last stage; ``n_slack`` extra variables ``e >= 0`` live there (soft constraints).
    The parameter vector is ``[x0 (12), p_0 .. p_N, glob]``.
    """

    def __init__(self, name: str, params: QuadParams, N: int, h: float, integrator: str,
                 stage_cost, terminal_cost, n_stage: int, n_glob: int, terminal_ineq=None,
                 n_slack: int = 0, solver: str = 'fatrop', tol: float = 1e-7, max_iter: int = 100,
                 mu_init: float = 0.1, compile: bool = True, cache: Path | None = None):
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver '{solver}'; allowed: {list(SOLVERS)}")
        self.name, self.p, self.N, self.h, self.integrator = name, params, int(N), float(h), integrator
        self.solver_name, self.tol, self.max_iter, self.mu_init = solver, float(tol), int(max_iter), float(mu_init)
        self.n_stage, self.n_glob, self.n_slack = n_stage, n_glob, n_slack
        self.F = discrete_step(params, h, integrator)
        N = self.N
        self.nv = NX * (N + 1) + NU * N + n_slack
        self.np_ = NX + n_stage * (N + 1) + n_glob

        P = ca.SX.sym('P', self.np_)
        x0p = P[:NX]
        pk = [P[NX + k * n_stage: NX + (k + 1) * n_stage] for k in range(N + 1)]
        glob = P[NX + (N + 1) * n_stage:]
        X = [ca.SX.sym(f'x{k}', NX) for k in range(N + 1)]
        U = [ca.SX.sym(f'u{k}', NU) for k in range(N)]
        E = ca.SX.sym('e', n_slack)
        w, g, eq = [], [], []
        J = 0
        for k in range(N):
            w += [X[k], U[k]]
            J += stage_cost(X[k], U[k], pk[k], glob)
            g.append(X[k + 1] - self.F(X[k], U[k]))
            eq += [True] * NX
            if k == 0:
                g.append(X[0] - x0p)
                eq += [True] * NX
        w.append(X[N])
        if n_slack:
            w.append(E)
        J += terminal_cost(X[N], pk[N], glob, E)
        lbg = [0.0] * len(eq)
        ubg = [0.0] * len(eq)
        if terminal_ineq is not None:
            c, lb, ub = terminal_ineq(X[N], pk[N], glob, E)
            g.append(c)
            eq += [False] * c.shape[0]
            lbg += list(lb)
            ubg += list(ub)
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
        self._zg = np.zeros(len(lbg))
        self.ng = len(eq)
        self._nlp = {'x': ca.vertcat(*w), 'f': J, 'g': ca.vertcat(*g), 'p': P}
        self._xi = np.array([np.arange(NX) + k * (NX + NU) for k in range(N + 1)])
        self._ui = np.array([np.arange(NU) + k * (NX + NU) + NX for k in range(N)])
        self._equality = eq
        self.lbx, self.ubx = self._bounds()
        self._zx = np.zeros(self.nv)
        self.compiled = False
        self.cache_hit = False
        self.library: Path | None = None
        t0 = time.perf_counter()
        self.solver = self._make_solver(compile, cache_dir() if cache is None else Path(cache))
        self.build_time_s = time.perf_counter() - t0

    # -- indices -------------------------------------------------------------------------------
    def x_slice(self, k: int) -> slice:
        s = k * (NX + NU)
        return slice(s, s + NX)

    def u_slice(self, k: int) -> slice:
        s = k * (NX + NU) + NX
        return slice(s, s + NU)

    @property
    def e_slice(self) -> slice:
        s = NX * (self.N + 1) + NU * self.N
        return slice(s, s + self.n_slack)

    def unpack(self, wv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Decision vector -> (X (N+1, 12), U (N, 4), slacks)."""
        wv = np.asarray(wv, dtype=float).ravel()
        return wv[self._xi], wv[self._ui], wv[self.e_slice]

    def pack(self, X, U, E=None) -> np.ndarray:
        wv = np.zeros(self.nv)
        wv[self._xi] = X
        wv[self._ui] = U
        if self.n_slack and E is not None:
            wv[self.e_slice] = E
        return wv

    def _bounds(self):
        lbx = np.full(self.nv, -np.inf)
        ubx = np.full(self.nv, np.inf)
        for k in range(1, self.N + 1):
            s = self.x_slice(k).start
            for i, lim in zip(_ANGLE_IDX, _ANGLE_LIM):
                lbx[s + i], ubx[s + i] = -lim, lim
        for k in range(self.N):
            lbx[self.u_slice(k)] = self.p.u_min
            ubx[self.u_slice(k)] = self.p.u_max
        if self.n_slack:
            lbx[self.e_slice] = 0.0
        return lbx, ubx

    # -- solver ----------------------------------------------------------------------------------
    def _options(self) -> dict:
        # lam_p (sensitivities w.r.t. the parameters) is not needed and costs an extra evaluation
        opts = {'print_time': False, 'error_on_fail': False, 'calc_lam_p': False}
        if self.solver_name == 'fatrop':
            opts.update({'structure_detection': 'auto', 'equality': self._equality,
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

    def _plugin(self) -> str:
        return 'fatrop' if self.solver_name == 'fatrop' else 'ipopt'

    def _make_solver(self, compile: bool, cache: Path):
        plugin = self._plugin()
        opts = self._options()
        sym = ca.nlpsol(self.name, plugin, self._nlp, dict(opts, expand=True))
        if not compile:
            return sym
        cc = os.environ.get('CC') or shutil.which('gcc') or shutil.which('cc')
        if not cc:
            warnings.warn('quad_psmc: no C compiler found; the MPC solver runs uncompiled (slower)',
                          RuntimeWarning, stacklevel=3)
            return sym
        try:
            lib = self._compiled_library(sym, plugin, cc, cache)
            try:
                solver = ca.nlpsol(self.name, plugin, str(lib), opts)
            except Exception:
                if not self.cache_hit:
                    raise
                lib.unlink(missing_ok=True)   # a damaged cached library: build it again, once
                self.cache_hit = False
                lib = self._compiled_library(sym, plugin, cc, cache)
                solver = ca.nlpsol(self.name, plugin, str(lib), opts)
        except Exception as exc:  # compiler or loader trouble: keep running, uncompiled
            warnings.warn(f'quad_psmc: compiling the MPC solver failed ({str(exc).splitlines()[0]}); '
                          'running uncompiled (slower)', RuntimeWarning, stacklevel=3)
            return sym
        self.compiled, self.library = True, lib
        return solver

    def _compiled_library(self, sym, plugin: str, cc: str, cache: Path) -> Path:
        cg = ca.CodeGenerator('qpsmc_nlp.c', {'with_header': False})
        cg.add(sym.oracle())
        for fn in ('nlp_f', 'nlp_g', 'nlp_grad_f', 'nlp_grad', 'nlp_jac_g', 'nlp_hess_l'):
            if sym.has_function(fn):
                cg.add(sym.get_function(fn))
        with tempfile.TemporaryDirectory(prefix='qpsmc_gen_') as tmp:
            src = Path(cg.generate(tmp + os.sep))
            code = src.read_bytes()
            key = hashlib.sha256(b'\0'.join([code, plugin.encode(), ' '.join(CFLAGS).encode(),
                                            ca.__version__.encode()])).hexdigest()[:20]
            lib = cache / f'{self.name}_{plugin}_{key}.so'
            if lib.is_file():
                self.cache_hit = True
                return lib
            cache.mkdir(parents=True, exist_ok=True)
            fd, tmp_lib = tempfile.mkstemp(prefix=lib.stem + '.', suffix='.so.tmp', dir=cache)
            os.close(fd)
            try:
                res = subprocess.run([*shlex.split(cc), *CFLAGS, str(src), '-o', tmp_lib], capture_output=True,
                                     text=True)
                if res.returncode != 0:
                    raise RuntimeError(f'{cc} failed: {res.stderr.strip()[:300]}')
                os.replace(tmp_lib, lib)  # atomic: concurrent builders never see a partial file
            finally:
                if os.path.exists(tmp_lib):
                    os.unlink(tmp_lib)
            meta = {'name': self.name, 'plugin': plugin, 'N': self.N, 'h': self.h,
                    'integrator': self.integrator, 'params': self.p.__dict__, 'cflags': list(CFLAGS),
                    'casadi': ca.__version__, 'created': time.strftime('%Y-%m-%dT%H:%M:%S')}
            lib.with_suffix('.json').write_text(json.dumps(meta, indent=1))
        return lib

    def solve(self, pvec, w0, lam_x0=None, lam_g0=None, duals: bool = True) -> dict:
        """One NLP solve: 'x', 'f' (and 'lam_x', 'lam_g' when ``duals``), 'stats', 'time_s'."""
        args = [w0, pvec, self.lbx, self.ubx, self.lbg, self.ubg,
                self._zx if lam_x0 is None else lam_x0, self._zg if lam_g0 is None else lam_g0]
        t0 = time.perf_counter()
        res = self.solver.call(args)
        dt = time.perf_counter() - t0
        out = {'x': res[0].full().ravel(), 'f': float(res[1]), 'stats': self.solver.stats(), 'time_s': dt}
        if duals:
            out['lam_x'] = res[3].full().ravel()
            out['lam_g'] = res[4].full().ravel()
        return out

    def gaps(self, X, U) -> np.ndarray:
        """Shooting gaps ``x_{k+1} - F(x_k, u_k)`` evaluated independently in numpy, (N, 12)."""
        return np.stack([X[k + 1] - numpy_step(X[k], U[k], self.p, self.h, self.integrator)
                         for k in range(self.N)])


def solver_status(solver_name: str, stats: dict) -> tuple[bool, str]:
    """(success, status string) from CasADi's solver stats."""
    ok = bool(stats.get('success', False))
    if solver_name == 'fatrop':
        flag = stats.get('return_status', '?')
        return ok, 'Solve_Succeeded' if ok else f'fatrop_return_flag_{flag}'
    return ok, str(stats.get('return_status', 'unknown'))


# ---------------------------------------------------------------------------------------------
# references
# ---------------------------------------------------------------------------------------------
def canonical_euler(x) -> np.ndarray:
    """The same attitude with ``phi, psi`` in [-pi, pi) and ``|theta| <= pi/2``.

    The plant integrates Euler angles without wrapping: after a full roll ``phi = -2 pi`` is level
    but lies outside the OCP's angle box (the problem would stay infeasible). ZYX angles
    ``(phi, theta, psi)`` and ``(phi + pi, pi - theta, psi + pi)`` are one rotation (pitch rate
    changes sign).
    """
    x = np.array(x, dtype=float)
    phi, theta, psi = wrap_angle(x[6]), wrap_angle(x[8]), wrap_angle(x[10])
    if abs(theta) > math.pi / 2:
        phi, theta, psi = wrap_angle(phi + math.pi), wrap_angle(math.pi - theta), wrap_angle(psi + math.pi)
        x[9] = -x[9]
    x[6], x[8], x[10] = phi, theta, psi
    return x


def horizon_reference(ref: Preview, N: int, h: float, x0_psi: float, p: QuadParams, rate_mode: str,
                      att_mode: str = 'flatness'):
    """Reference over the horizon (N+1 rows, paper state layout), u_ref (N+1, 4), attitude row 0.

    Yaw references are unwrapped to the branch nearest the (wrapped) measured yaw so that the yaw
    error is the short way round. ``att_mode='level'`` puts ``phi_d = theta_d = 0`` in the state
    reference (no attitude feed-forward; the reported attitude_ref stays the flatness one).
    """
    if len(ref) < N + 1:
        raise ValueError(f'preview has {len(ref)} rows; this controller needs horizon + 1 = {N + 1}')
    if N >= 1:
        step = float(ref.t[1] - ref.t[0])
        if abs(step - h) > 1e-6:
            raise ValueError(f'preview sampled every {step:g} s; this controller needs preview_step = {h:g} s')
    pos, vel, acc = ref.pos[:N + 1], ref.vel[:N + 1], ref.acc[:N + 1]
    yaw_raw = np.asarray(ref.yaw[:N + 1], dtype=float)
    yaw = x0_psi + (yaw_raw - x0_psi + math.pi) % (2 * math.pi) - math.pi
    phi, theta, nV = flatness_attitude(acc, yaw_raw, p.g)
    att0 = np.array([phi[0], theta[0], float(yaw_raw[0])])
    if att_mode == 'level':
        phi, theta = np.zeros(N + 1), np.zeros(N + 1)
    if rate_mode == 'diff' and N >= 1:
        dphi, dtheta = np.gradient(phi, h), np.gradient(theta, h)
    else:
        dphi, dtheta = np.zeros(N + 1), np.zeros(N + 1)
    r = np.column_stack([pos[:, 0], vel[:, 0], pos[:, 1], vel[:, 1], pos[:, 2], vel[:, 2],
                         phi, dphi, theta, dtheta, yaw, ref.yaw_rate[:N + 1]])
    u_ref = np.zeros((N + 1, NU))
    u_ref[:, 0] = p.m * nV
    return r, u_ref, att0


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------
COMMON_GAIN_KEYS = ('solver', 'horizon', 'prediction_step', 'integrator', 'R', 'tol', 'max_iter', 'mu_init',
                    'budget_ms', 'force_failure_every', 'attitude_ref', 'attitude_rate_ref', 'compile')
ATT_REFS = ('flatness', 'level')


def gain_vector(g: dict, key: str, n: int, default, positive: bool = False) -> np.ndarray:
    arr = np.asarray(g.get(key, default), dtype=float).ravel()
    if arr.size != n:
        raise ValueError(f"gain '{key}' needs {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (positive and np.any(arr <= 0)):
        raise ValueError(f"gain '{key}' must be finite and {'> 0' if positive else '>= 0'}, got {arr.tolist()}")
    return arr


def gain_float(g: dict, key: str, default: float, lo: float = 0.0, lo_open: bool = False) -> float:
    if isinstance(g.get(key), (bool, np.bool_)):
        raise ValueError(f"gain '{key}' must be a number, got {g.get(key)!r}")
    try:
        v = float(g.get(key, default))
    except (TypeError, ValueError):
        raise ValueError(f"gain '{key}' must be a number, got {g.get(key)!r}") from None
    if not math.isfinite(v) or v < lo or (lo_open and v <= lo):
        raise ValueError(f"gain '{key}' must be finite and {'>' if lo_open else '>='} {lo}, got {v}")
    return v


def gain_int(g: dict, key: str, default: int, lo: int) -> int:
    v = g.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) and not (
            isinstance(v, float) and v.is_integer()):
        raise ValueError(f"gain '{key}' must be an integer, got {v!r}")
    v = int(v)
    if v < lo:
        raise ValueError(f"gain '{key}' must be >= {lo}, got {v}")
    return v


def gain_choice(g: dict, key: str, default: str, allowed) -> str:
    v = g.get(key, default)
    if v not in allowed:
        raise ValueError(f"gain '{key}' must be one of {list(allowed)}, got {v!r}")
    return v


def gain_bool(g: dict, key: str, default: bool) -> bool:
    v = g.get(key, default)
    if not isinstance(v, (bool, np.bool_)):
        raise ValueError(f"gain '{key}' must be true or false, got {v!r}")
    return bool(v)


# ---------------------------------------------------------------------------------------------
# the controller base: warm start, fallback chain, bookkeeping
# ---------------------------------------------------------------------------------------------
class PredictiveController(Controller):
    """Receding-horizon controller on a ``ShootingOCP``; subclasses define the costs.

    Subclasses implement ``_specific_keys``, ``_parse_specific(g)``, ``_build_ocp(solver, compile)``
    and ``_parameters(x0, r, u_ref) -> (pvec, extra_info)``, and may override ``_post(info, sol)``.
    """

    name = 'predictive'
    _specific_keys: tuple = ()
    _default_integrator = 'rk4'

    def __init__(self, params: QuadParams, dt: float = 0.01, gains: dict | None = None):
        super().__init__(params, dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be > 0, got {dt}')
        g = dict(gains or {})
        allowed = COMMON_GAIN_KEYS + self._specific_keys
        unknown = sorted(set(g) - set(allowed))
        if unknown:
            raise ValueError(f"unknown {self.name} gain(s) {unknown}; allowed: {list(allowed)}")
        self.solver_name = gain_choice(g, 'solver', 'fatrop', SOLVERS)
        self.N = gain_int(g, 'horizon', 15, 1)
        self.h = gain_float(g, 'prediction_step', dt, lo=0.0, lo_open=True)
        if self.h < dt - 1e-12:
            raise ValueError(f"gain 'prediction_step' must be >= the control period {dt}, got {self.h}")
        self.integrator = gain_choice(g, 'integrator', self._default_integrator, INTEGRATORS)
        self.R = gain_vector(g, 'R', 4, [1.0, 1e-2, 1e-2, 1e-3])
        self.tol = gain_float(g, 'tol', 1e-7, lo=0.0, lo_open=True)
        self.max_iter = gain_int(g, 'max_iter', 100, 1)
        self.mu_init = gain_float(g, 'mu_init', 0.1, lo=0.0, lo_open=True)
        self.budget_s = gain_float(g, 'budget_ms', 0.0) * 1e-3
        self.force_failure_every = gain_int(g, 'force_failure_every', 0, 0)
        self.att_mode = gain_choice(g, 'attitude_ref', 'flatness', ATT_REFS)
        self.rate_mode = gain_choice(g, 'attitude_rate_ref', 'diff', ATT_RATE_REFS)
        self.compile = gain_bool(g, 'compile', True)
        self._parse_specific(g)
        self.ocp: ShootingOCP | None = None
        self._dsmc = None
        self._forced_pending = 0
        self.fallbacks_total = 0
        self.reset()

    # -- interface -----------------------------------------------------------------------------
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
        self._dsmc_active = False
        self.fallbacks_total = 0
        self.failures_total = 0
        if self._dsmc is not None:
            self._dsmc.reset()

    def warmup(self) -> None:
        """Build or load the compiled solver and solve one hover problem; then reset."""
        self._ensure_ocp()
        from quad_psmc.core.trajectories import make_trajectory
        ref = make_trajectory('hover').preview(0.0, self.N + 1, self.h)
        self.compute(np.zeros(NX), ref)
        self.reset()

    def force_failure(self, n: int = 1) -> None:
        """Test hook: the next ``n`` solves are treated as failed (the solver is not run)."""
        self._forced_pending += int(n)

    @property
    def last_plan(self):
        """(X (N+1, 12), U (N, 4)) of the last good solve, or None."""
        return None if self._plan is None else (self._plan[1], self._plan[2])

    # -- internals -----------------------------------------------------------------------------
    def _ensure_ocp(self) -> ShootingOCP:
        if self.ocp is None:
            self.ocp = self._build_ocp(self.solver_name, self.compile)
        return self.ocp

    def _fallback_dsmc(self):
        if self._dsmc is None:
            from quad_psmc.io.config import RESCUE_GAIN_SET, ConfigError, gain_set
            from quad_psmc.controllers.dsmc import DSMC
            try:
                gains = gain_set(RESCUE_GAIN_SET, 'dsmc')
            except (ConfigError, OSError) as exc:
                warnings.warn(f'quad_psmc: {RESCUE_GAIN_SET} dsmc gains unavailable ({exc}); '
                              'fallback uses DSMC defaults',
                              RuntimeWarning, stacklevel=2)
                gains = {}
            gains['saturate'] = True
            self._dsmc = DSMC(self.p, self.dt, gains)
        return self._dsmc

    def _initial_guess(self, x0, r, u_ref):
        ocp = self.ocp
        if self._warm is not None:
            w_prev, lam_x, lam_g, k_prev = self._warm
            X, U, E = ocp.unpack(w_prev)
            # shift the plan by the time elapsed since it was computed (one stage when h == dt):
            # states interpolated linearly, inputs piecewise constant, the tail held
            shift = (self._k - k_prev) * self.dt / self.h
            t = np.minimum(np.arange(self.N + 1) + shift, self.N)
            i0 = np.minimum(np.floor(t + 1e-9).astype(int), self.N)
            a = (t - i0)[:, None]
            Xg = X[i0] * (1 - a) + X[np.minimum(i0 + 1, self.N)] * a
            Ug = U[np.minimum(i0[:self.N], self.N - 1)]
            Xg[0] = x0
            w0 = ocp.pack(Xg, Ug, E)
            if self.solver_name == 'ipopt':
                return w0, lam_x, lam_g
            return w0, None, None
        X = np.tile(x0, (self.N + 1, 1))
        U = np.clip(u_ref[:self.N], self.p.u_min, self.p.u_max)
        return ocp.pack(X, U), None, None

    def _shifted_from(self, plan):
        """u of ``plan`` at the current time (step 1 when h == dt), or None if none / ran out."""
        if plan is None:
            return None
        k_plan, _, U = plan
        j = int(math.floor((self._k - k_plan) * self.dt / self.h + 1e-9))
        return U[j] if j < self.N else None

    def compute(self, x: np.ndarray, ref: Preview) -> ControlOutput:
        ocp = self._ensure_ocp()
        x = np.asarray(x, dtype=float).ravel()
        if x.size != NX or not np.all(np.isfinite(x)):
            raise ValueError(f'{self.name}: state must be 12 finite values')
        if not ref.is_finite():
            raise ValueError(f'{self.name}: preview contains non-finite values')
        x0 = canonical_euler(x)   # angles in the boxes' branch; the yaw reference follows (short way)
        r, u_ref, att0 = horizon_reference(ref, self.N, self.h, x0[10], self.p, self.rate_mode, self.att_mode)
        pvec, extra = self._parameters(x0, r, u_ref)

        info = {'solver': self.solver_name, 'fallback': None, 'iterations': 0, 'solve_time_s': 0.0}
        prev_plan = self._plan       # what a fallback shifts along (the plan known at the deadline)
        reason, sol = None, None
        forced = self._forced_pending > 0 or (
            self.force_failure_every > 0 and (self._k + 1) % self.force_failure_every == 0)
        if forced:
            self._forced_pending = max(0, self._forced_pending - 1)
            reason, status = 'forced', 'forced_failure'
        else:
            w0, lam_x0, lam_g0 = self._initial_guess(x0, r, u_ref)
            try:
                sol = ocp.solve(pvec, w0, lam_x0, lam_g0, duals=self.solver_name == 'ipopt')
            except Exception as exc:  # a solver exception must not take the command away
                reason, status = 'exception', f'exception: {str(exc).splitlines()[0][:120]}'
            if sol is not None:
                ok, status = solver_status(self.solver_name, sol['stats'])
                info['solve_time_s'] = sol['time_s']
                info['iterations'] = int(sol['stats'].get('iter_count', 0))
                info['cost'] = sol['f']
                if not all(np.all(np.isfinite(sol[k])) for k in ('x', 'lam_x', 'lam_g') if k in sol):
                    reason, status = 'non_finite', 'non_finite'
                    self._warm = None
                else:
                    self._warm = (sol['x'], sol.get('lam_x'), sol.get('lam_g'), self._k)
                    if not ok:
                        reason = 'solver_failed'
                    else:
                        X, U, _ = ocp.unpack(sol['x'])
                        self._plan = (self._k, X, U)
                        if self.budget_s > 0 and sol['time_s'] > self.budget_s:
                            # Late: at the deadline the vehicle got the fallback. The late plan is
                            # kept as warm start and as the plan later fallbacks shift along.
                            reason = 'over_budget'
                            status += '+over_budget'
        info['solver_status'] = status

        if reason is None:
            u = self._plan[2][0]
            self._dsmc_active = False
        else:
            self.failures_total += 1
            u = self._shifted_from(prev_plan)
            if u is not None:
                info['fallback'] = 'shifted'
                self._dsmc_active = False
            else:
                dsmc = self._fallback_dsmc()
                if not self._dsmc_active:
                    dsmc.reset()     # its desired-angle rate filter must not see stale angles
                self._dsmc_active = True
                rows = 2 if (abs(self.h - self.dt) < 1e-12 and len(ref) > 1) else 1
                dref = Preview(ref.t[:rows], ref.pos[:rows], ref.vel[:rows], ref.acc[:rows],
                               ref.yaw[:rows], ref.yaw_rate[:rows])
                u = dsmc.compute(x0, dref).u
                info['fallback'] = 'dsmc'
            self.fallbacks_total += 1
            info['failure_reason'] = reason
        # the optimiser's own first input (or the fallback's) before the eq. 28 clip: claim 5 is
        # decided on it, not on the clipped command (which is inside the box by construction)
        info['u_raw'] = np.asarray(u, dtype=float).copy()
        u = np.clip(info['u_raw'], self.p.u_min, self.p.u_max)
        info['fallbacks_total'] = self.fallbacks_total
        info.update(extra)
        if sol is not None and reason in (None, 'over_budget'):
            self._post(info, sol)
        self._k += 1
        return ControlOutput(u=u, attitude_ref=att0, info=info)

    def _post(self, info: dict, sol: dict) -> None:
        """Subclass hook: add solution-dependent info."""

    # -- subclass API --------------------------------------------------------------------------
    def _parse_specific(self, g: dict) -> None:
        raise NotImplementedError

    def _build_ocp(self, solver: str, compile: bool) -> ShootingOCP:
        raise NotImplementedError

    def _parameters(self, x0, r, u_ref):
        raise NotImplementedError

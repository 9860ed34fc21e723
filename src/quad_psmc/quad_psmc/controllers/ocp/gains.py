"""Gain checking for the predictive controllers: one-line ``ValueError`` naming the key and what is
allowed; the common keys of NMPC and PSMC parsed into ``CommonGains``."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_psmc.controllers.gains import check_gain_vector
from quad_psmc.controllers.ocp.dynamics import INTEGRATORS

#: Converged NLP solvers (the reference) and the real-time iteration.
NLP_SOLVERS = ('fatrop', 'ipopt', 'ipopt_paper')
SOLVERS = NLP_SOLVERS + ('rti',)
#: QP solvers the real-time iteration can use (all from the pinned CasADi): HPIPM (Riccati-based
#: interior point on the stage structure) through its own C interface, the whole solve one compiled
#: call, is the fastest here; 'hpipm_casadi' is the same solver through CasADi's QP interface (the
#: path before, kept for comparison); the others are for comparison too.
RTI_QP_SOLVERS = ('hpipm', 'hpipm_casadi', 'osqp', 'qrqp')
ATT_REFS = ('flatness', 'level')
ATT_RATE_REFS = ('diff', 'zero')
DEFAULT_SOLVER = 'rti'
COMMON_GAIN_KEYS = ('solver', 'horizon', 'prediction_step', 'integrator', 'R', 'tol', 'max_iter', 'mu_init',
                    'budget_ms', 'force_failure_every', 'attitude_ref', 'attitude_rate_ref', 'compile',
                    'rti_qp', 'rti_iterations', 'rti_cold_iterations', 'rti_tol', 'rti_time_ms', 'fallback_dsmc')


def gain_vector(g: dict, key: str, n: int, default, positive: bool = False) -> np.ndarray:
    """``g[key]`` (or ``default``) as a checked gain array (``controllers.gains.check_gain_vector``)."""
    return check_gain_vector(key, g.get(key, default), n, positive)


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


def gain_dict(g: dict, key: str) -> dict | None:
    v = g.get(key)
    if v is not None and not isinstance(v, dict):
        raise ValueError(f"gain '{key}' must be a mapping of gains, got {v!r}")
    return None if v is None else dict(v)


@dataclass(frozen=True)
class RTIOptions:
    """Real-time iteration: ``iterations`` SQP iterations per control step from the shifted last
    solution; without a warm start up to ``cold_iterations``, stopping once a step is below ``tol``;
    with ``time_s > 0`` more iterations (up to ``cold_iterations``) while they fit in ``time_s``."""

    qp: str = 'hpipm'
    iterations: int = 1
    cold_iterations: int = 30
    tol: float = 1e-8
    time_s: float = 0.0


@dataclass(frozen=True)
class CommonGains:
    solver: str
    N: int
    h: float
    integrator: str
    R: np.ndarray
    tol: float
    max_iter: int
    mu_init: float
    budget_s: float
    force_failure_every: int
    att_mode: str
    rate_mode: str
    compile: bool
    rti: RTIOptions
    fallback_dsmc: dict | None


def check_keys(name: str, g: dict, specific: tuple) -> None:
    allowed = COMMON_GAIN_KEYS + specific
    unknown = sorted(set(g) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {name} gain(s) {unknown}; allowed: {list(allowed)}")


def parse_solver(g: dict) -> str:
    v = g.get('solver', DEFAULT_SOLVER)
    if v not in SOLVERS:
        raise ValueError(f"gain 'solver' must be one of {list(NLP_SOLVERS)} (converged) or 'rti' "
                         f"(real-time iteration), got {v!r}")
    return v


def parse_rti(g: dict) -> RTIOptions:
    return RTIOptions(qp=gain_choice(g, 'rti_qp', 'hpipm', RTI_QP_SOLVERS),
                      iterations=gain_int(g, 'rti_iterations', 1, 1),
                      cold_iterations=gain_int(g, 'rti_cold_iterations', 30, 1),
                      tol=gain_float(g, 'rti_tol', 1e-8, lo=0.0, lo_open=True),
                      time_s=gain_float(g, 'rti_time_ms', 0.0) * 1e-3)


def parse_common(g: dict, dt: float, default_integrator: str) -> CommonGains:
    h = gain_float(g, 'prediction_step', dt, lo=0.0, lo_open=True)
    if h < dt - 1e-12:
        raise ValueError(f"gain 'prediction_step' must be >= the control period {dt}, got {h}")
    return CommonGains(
        solver=parse_solver(g), N=gain_int(g, 'horizon', 15, 1), h=h,
        integrator=gain_choice(g, 'integrator', default_integrator, INTEGRATORS),
        R=gain_vector(g, 'R', 4, [1.0, 1e-2, 1e-2, 1e-3]),
        tol=gain_float(g, 'tol', 1e-7, lo=0.0, lo_open=True), max_iter=gain_int(g, 'max_iter', 100, 1),
        mu_init=gain_float(g, 'mu_init', 0.1, lo=0.0, lo_open=True),
        budget_s=gain_float(g, 'budget_ms', 0.0) * 1e-3,
        force_failure_every=gain_int(g, 'force_failure_every', 0, 0),
        att_mode=gain_choice(g, 'attitude_ref', 'flatness', ATT_REFS),
        rate_mode=gain_choice(g, 'attitude_rate_ref', 'diff', ATT_RATE_REFS),
        compile=gain_bool(g, 'compile', True), rti=parse_rti(g), fallback_dsmc=gain_dict(g, 'fallback_dsmc'))

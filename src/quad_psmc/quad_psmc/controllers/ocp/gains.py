"""Gain checking for the predictive controllers: one-line ``ValueError`` naming the key and what is
allowed; the common keys of NMPC and PSMC (``COMMON_DEFAULTS``) parsed into ``CommonGains``."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_psmc.controllers.defaults import COMMON
from quad_psmc.controllers.gains import check_gain_vector
from quad_psmc.controllers.ocp.dynamics import INTEGRATORS

#: Converged NLP solvers (the reference) and the real-time iteration.
NLP_SOLVERS = ('fatrop', 'ipopt', 'ipopt_paper')
SOLVERS = NLP_SOLVERS + ('rti',)
#: QP solvers the real-time iteration can use (all from the pinned CasADi): HPIPM (Riccati-based
#: interior point on the stage structure) is the fastest here; the others are for comparison.
RTI_QP_SOLVERS = ('hpipm', 'osqp', 'qrqp')
ATT_REFS = ('flatness', 'level')
ATT_RATE_REFS = ('diff', 'zero')
DEFAULT_SOLVER = 'rti'
#: the solver options of NMPC and PSMC and what a gain set that leaves one out gets
COMMON_DEFAULTS = COMMON
COMMON_GAIN_KEYS = tuple(COMMON_DEFAULTS) + ('integrator',)


def gain_vector(g: dict, key: str, n: int, positive: bool = False) -> np.ndarray:
    """``g[key]`` as a checked gain array (``controllers.gains.check_gain_vector``)."""
    return check_gain_vector(key, g[key], n, positive)


def gain_float(g: dict, key: str, lo: float = 0.0, lo_open: bool = False) -> float:
    v = g[key]
    if isinstance(v, (bool, np.bool_)):
        raise ValueError(f"gain '{key}' must be a number, got {v!r}")
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"gain '{key}' must be a number, got {g[key]!r}") from None
    if not math.isfinite(v) or v < lo or (lo_open and v <= lo):
        raise ValueError(f"gain '{key}' must be finite and {'>' if lo_open else '>='} {lo}, got {v}")
    return v


def gain_int(g: dict, key: str, lo: int) -> int:
    v = g[key]
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) and not (
            isinstance(v, float) and v.is_integer()):
        raise ValueError(f"gain '{key}' must be an integer, got {v!r}")
    v = int(v)
    if v < lo:
        raise ValueError(f"gain '{key}' must be >= {lo}, got {v}")
    return v


def gain_choice(g: dict, key: str, allowed) -> str:
    v = g[key]
    if v not in allowed:
        raise ValueError(f"gain '{key}' must be one of {list(allowed)}, got {v!r}")
    return v


def gain_bool(g: dict, key: str) -> bool:
    v = g[key]
    if not isinstance(v, (bool, np.bool_)):
        raise ValueError(f"gain '{key}' must be true or false, got {v!r}")
    return bool(v)


def gain_dict(g: dict, key: str) -> dict | None:
    v = g[key]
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


def parse_solver(g: dict) -> str:
    v = g['solver']
    if v not in SOLVERS:
        raise ValueError(f"gain 'solver' must be one of {list(NLP_SOLVERS)} (converged) or 'rti' "
                         f"(real-time iteration), got {v!r}")
    return v


def parse_rti(g: dict) -> RTIOptions:
    return RTIOptions(qp=gain_choice(g, 'rti_qp', RTI_QP_SOLVERS), iterations=gain_int(g, 'rti_iterations', 1),
                      cold_iterations=gain_int(g, 'rti_cold_iterations', 1),
                      tol=gain_float(g, 'rti_tol', lo=0.0, lo_open=True), time_s=gain_float(g, 'rti_time_ms') * 1e-3)


def parse_common(g: dict, dt: float) -> CommonGains:
    """The common solver options of a whole gain dict (``prediction_step`` None: ``dt``)."""
    h = dt if g['prediction_step'] is None else gain_float(g, 'prediction_step', lo=0.0, lo_open=True)
    if h < dt - 1e-12:
        raise ValueError(f"gain 'prediction_step' must be >= the control period {dt}, got {h}")
    return CommonGains(
        solver=parse_solver(g), N=gain_int(g, 'horizon', 1), h=h, integrator=gain_choice(g, 'integrator', INTEGRATORS),
        R=gain_vector(g, 'R', 4), tol=gain_float(g, 'tol', lo=0.0, lo_open=True), max_iter=gain_int(g, 'max_iter', 1),
        mu_init=gain_float(g, 'mu_init', lo=0.0, lo_open=True), budget_s=gain_float(g, 'budget_ms') * 1e-3,
        force_failure_every=gain_int(g, 'force_failure_every', 0),
        att_mode=gain_choice(g, 'attitude_ref', ATT_REFS), rate_mode=gain_choice(g, 'attitude_rate_ref', ATT_RATE_REFS),
        compile=gain_bool(g, 'compile'), rti=parse_rti(g), fallback_dsmc=gain_dict(g, 'fallback_dsmc'))

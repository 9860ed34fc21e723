"""The paper's performance indexes (eqs. 29-31) and this project's extras (docs/model.md §7). No ROS.

All functions take plain arrays aligned on control steps.
"""
from __future__ import annotations

import math

import numpy as np

from quad_psmc.core.model import QuadParams

INPUTS = ('T', 'tau_x', 'tau_y', 'tau_z')
AXES = ('x', 'y', 'z')
WIND_COMPONENTS = ('u', 'v', 'w', 'p', 'q', 'r')
#: position error (m) below which a run counts as settled on its reference (settle_time_s)
SETTLE_TOL_M = 0.1
#: a run whose position error exceeds this (m), or whose state is not finite, has diverged
DIVERGENCE_LIMIT_M = 10.0
#: frequency (Hz) above which an input's power counts as chattering (chatter_share): well above
#: the references and the gusts' attitude response (a few Hz), below the 50 Hz Nyquist frequency
CHATTER_HZ = 10.0


def cse(u: np.ndarray) -> list[float]:
    """Control signal energy per input: ``sum_k u_j[k]^2`` (eq. 29)."""
    u = np.asarray(u, dtype=float)
    return (u**2).sum(axis=0).tolist()


def cee(u: np.ndarray) -> list[float]:
    """Control effort energy per input: ``sum_k (u_j[k] - u_j[k-1])^2`` (eq. 29), k from the 2nd step."""
    u = np.asarray(u, dtype=float)
    return (np.diff(u, axis=0) ** 2).sum(axis=0).tolist() if len(u) > 1 else [0.0] * u.shape[1]


def chatter_share(u: np.ndarray, dt: float, f_hz: float = CHATTER_HZ) -> list[float]:
    """Per input, the share of its power at frequencies above ``f_hz``: the input minus its
    least-squares line, Hann-windowed, its periodogram summed above ``f_hz`` over the sum of
    every bin but the mean's. 0 for a constant or smooth input, about ``1 - 2 f_hz dt`` for white
    noise; NaN with fewer than 8 steps."""
    u = np.asarray(u, dtype=float)
    n = len(u)
    if n < 8:
        return [math.nan] * (u.shape[1] if u.ndim == 2 else 4)
    k = np.arange(n, dtype=float)
    A = np.column_stack([np.ones(n), k])
    resid = u - A @ np.linalg.lstsq(A, u, rcond=None)[0]
    p = np.abs(np.fft.rfft(resid * np.hanning(n)[:, None], axis=0)) ** 2
    f = np.fft.rfftfreq(n, dt)
    total, high = p[1:].sum(axis=0), p[f > f_hz].sum(axis=0)
    flat = resid.var(axis=0) <= 1e-20 * np.maximum(1.0, np.abs(u).max(axis=0)) ** 2   # constant or a line
    return np.where(flat, 0.0, high / np.where(total > 0, total, 1.0)).tolist()


def prmse_cm(ref_pos: np.ndarray, pos: np.ndarray) -> float:
    """eq. 30, in centimetres."""
    e = np.asarray(ref_pos, float) - np.asarray(pos, float)
    return float(100 * math.sqrt(np.mean(np.sum(e**2, axis=1)))) if len(e) else math.nan


def armse_deg(ref_euler: np.ndarray, euler: np.ndarray) -> float:
    """eq. 31, in degrees; angle differences wrapped to [-pi, pi)."""
    e = np.asarray(ref_euler, float) - np.asarray(euler, float)
    e = (e + math.pi) % (2 * math.pi) - math.pi
    return float(math.degrees(math.sqrt(np.mean(np.sum(e**2, axis=1))))) if len(e) else math.nan


def max_position_error_m(ref_pos, pos) -> float:
    e = np.linalg.norm(np.asarray(ref_pos, float) - np.asarray(pos, float), axis=1)
    return float(e.max()) if len(e) else math.nan


def axis_max_errors_m(ref_pos, pos) -> list[float]:
    """Largest |error| per axis (x, y, z), metres."""
    e = np.abs(np.asarray(ref_pos, float) - np.asarray(pos, float))
    return e.max(axis=0).tolist() if len(e) else [math.nan] * 3


def settle_time_s(t_s, ref_pos, pos, tol_m: float = SETTLE_TOL_M) -> float | None:
    """The first time after which the position error stays below ``tol_m`` until the end (s,
    on the time axis of ``t_s``); None if the error is at or above ``tol_m`` at the last step."""
    t_s = np.asarray(t_s, float)
    e = np.linalg.norm(np.asarray(ref_pos, float) - np.asarray(pos, float), axis=1)
    if not len(e):
        return None
    bad = np.flatnonzero(~(e < tol_m))          # NaN counts as "not settled"
    if not len(bad):
        return float(t_s[0])
    if bad[-1] == len(e) - 1:
        return None
    return float(t_s[bad[-1] + 1])


def wind_stats(w: np.ndarray) -> dict:
    """RMS and max |.| of the six gust components (u, v, w in m/s; p, q, r in rad/s)."""
    w = np.asarray(w, dtype=float)
    if not len(w):
        return {'rms': [math.nan] * 6, 'max_abs': [math.nan] * 6}
    return {'rms': np.sqrt(np.mean(w**2, axis=0)).tolist(), 'max_abs': np.abs(w).max(axis=0).tolist()}


def bound_violations(u: np.ndarray, params: QuadParams, tol: float = 1e-9) -> dict:
    """Count, share, worst and mean excess over the eq. 28 box, per input (``mean_excess``: the
    excess averaged over every step, inside steps counting 0, in the input's units)."""
    u = np.asarray(u, dtype=float)
    lo, hi = params.u_min, params.u_max
    excess = np.maximum(u - hi, lo - u)
    over = excess > tol * np.maximum(1.0, np.abs(hi))
    n = max(len(u), 1)
    return {'count': over.sum(axis=0).astype(int).tolist(),
            'share': (over.sum(axis=0) / n).tolist(),
            'worst_excess': np.where(over.any(axis=0), np.where(over, excess, 0).max(axis=0), 0.0).tolist(),
            'mean_excess': (np.where(over, excess, 0).sum(axis=0) / n).tolist(),
            'any_steps': int(over.any(axis=1).sum())}


def timing(ms: np.ndarray) -> dict:
    ms = np.asarray(ms, dtype=float)
    if not len(ms):
        return {'mean': math.nan, 'p50': math.nan, 'p99': math.nan, 'max': math.nan}
    return {'mean': float(ms.mean()), 'p50': float(np.percentile(ms, 50)), 'p99': float(np.percentile(ms, 99)),
            'max': float(ms.max())}


def tracking_metrics(ref_pos, pos, ref_euler, euler, u_cmd, u_applied=None, compute_ms=None,
                     params: QuadParams | None = None) -> dict:
    """Everything of docs/model.md §7 that the aligned arrays allow."""
    params = params or QuadParams()
    out = {'steps': len(pos)}
    if ref_pos is not None:
        out['prmse_cm'] = prmse_cm(ref_pos, pos)
        out['max_position_error_m'] = max_position_error_m(ref_pos, pos)
    if ref_euler is not None:
        out['armse_deg'] = armse_deg(ref_euler, euler)
    if u_cmd is not None:
        out['cse'] = cse(u_cmd)
        out['cee'] = cee(u_cmd)
        out['bound_violations_cmd'] = bound_violations(u_cmd, params)
    if u_applied is not None:
        out['cse_applied'] = cse(u_applied)
        out['cee_applied'] = cee(u_applied)
        out['bound_violations_applied'] = bound_violations(u_applied, params)
    if compute_ms is not None:
        out['compute_time_ms'] = timing(compute_ms)
    return out


#: list-valued metrics and the names of their elements (for flat tables)
ELEMENT_NAMES = {'cse': INPUTS, 'cee': INPUTS, 'chatter_share': INPUTS, 'cse_applied': INPUTS, 'cee_applied': INPUTS,
                 'count': INPUTS, 'share': INPUTS, 'worst_excess': INPUTS, 'mean_excess': INPUTS,
                 'position_error_max_axis_m': AXES, 'rms': WIND_COMPONENTS, 'max_abs': WIND_COMPONENTS,
                 'window_s': ('t0', 't1')}


def flatten(metrics: dict, prefix: str = '') -> dict:
    """One level of ``name.sub.element`` keys (CSV columns); ``skipped`` becomes one text cell."""
    out = {}
    for k, v in metrics.items():
        key = f'{prefix}{k}'
        if k == 'skipped' and isinstance(v, dict):
            out[key] = '; '.join(f'{a}: {b}' for a, b in v.items())
        elif isinstance(v, dict):
            out.update(flatten(v, key + '.'))
        elif isinstance(v, (list, tuple)):
            names = ELEMENT_NAMES.get(k)
            for i, x in enumerate(v):
                out[f'{key}.{names[i] if names and i < len(names) else i}'] = x
        else:
            out[key] = v
    return out


def intersect_windows(a, b):
    """The overlap of time windows ``a`` and ``b`` ((t0, t1) s; ``b`` None: no limit), or None."""
    if b is None:
        return a
    lo, hi = max(a[0], b[0]), min(a[1], b[1])
    return (lo, hi) if hi > lo else None


def cell_value(v):
    """A CSV cell as the number, bool or text it was written from ('' is None)."""
    if not isinstance(v, str):
        return v
    if v == '':
        return None
    if v in ('True', 'true', 'False', 'false'):
        return v in ('True', 'true')
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if v.lstrip('-').isdigit() else f


def unflatten(flat: dict) -> dict:
    """The inverse of :func:`flatten` for one CSV row: ``name.sub.element`` keys back into
    nested dicts and element lists (``cse.T`` ... ``cse.tau_z`` -> ``cse: [...]``); cells are
    parsed back into numbers, bools and None."""
    out: dict = {}
    for key, raw in flat.items():
        parts, value = key.split('.'), cell_value(raw)
        node = out
        for p in parts[:-2]:
            node = node.setdefault(p, {})
        if len(parts) >= 2 and parts[-1] in ELEMENT_NAMES.get(parts[-2], ()):
            names = ELEMENT_NAMES[parts[-2]]
            lst = node.setdefault(parts[-2], [None] * len(names))
            lst[names.index(parts[-1])] = value
        elif len(parts) >= 2:
            node.setdefault(parts[-2], {})[parts[-1]] = value
        else:
            node[parts[-1]] = value
    return out


#: the per-step 95 % interval of a consistent estimator's NEES over 6 degrees of freedom
NEES_DOF = 6
NEES_BAND_6 = (1.2373442, 14.449375)


def nees_steps(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Per step ``e_k^T P_k^-1 e_k`` of errors ``err`` (n x d) and covariances ``cov`` (n x d x d)."""
    err = np.asarray(err, dtype=float)
    if not len(err):
        return np.zeros(0)
    sol = np.linalg.solve(np.asarray(cov, dtype=float), err[..., None])[..., 0]
    return np.einsum('ij,ij->i', err, sol)


def estimator_consistency(pose_err, pose_cov, twist_err, twist_cov) -> dict:
    """An estimator's consistency over a run from the errors of its pose (position, Euler angles)
    and twist (world velocity, body rates) and their 6 x 6 covariances: the mean NEES of each
    (6 for a consistent estimator), the share of steps inside the 95 % interval (0.95), and the
    RMS position and attitude errors."""
    n_pose, n_twist = nees_steps(pose_err, pose_cov), nees_steps(twist_err, twist_cov)
    lo, hi = NEES_BAND_6
    pe = np.asarray(pose_err, dtype=float)

    def mean(a):
        return float(np.mean(a)) if len(a) else math.nan

    return {'dof': NEES_DOF, 'pose_mean': mean(n_pose), 'twist_mean': mean(n_twist),
            'pose_in_band': mean((n_pose >= lo) & (n_pose <= hi)),
            'twist_in_band': mean((n_twist >= lo) & (n_twist <= hi)),
            'position_error_rms_m': float(np.sqrt(np.mean(np.sum(pe[:, :3]**2, axis=1)))) if len(pe) else math.nan,
            'attitude_error_rms_deg': float(np.degrees(np.sqrt(np.mean(np.sum(pe[:, 3:6]**2, axis=1)))))
            if len(pe) else math.nan}

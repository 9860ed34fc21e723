"""Analytic statistics of the Dryden model (docs/model.md §5): stationary variances, the
MIL-F-8785C one-sided PSDs and the autocorrelations of u, v, w, and the standard error of a
sample std; the references the generator in ``dryden.py`` is tested against. No ROS."""
from __future__ import annotations

import math

import numpy as np
import scipy.integrate

from quad_psmc.core.wind.dryden import DrydenParams, component_index, filter_constants, analytic_variance


def analytic_psd(component: str, omega, params: DrydenParams | None = None) -> np.ndarray:
    """MIL-F-8785C PSD ``Phi(omega) = |H(j omega)|^2`` of a raw component, ONE-SIDED in omega.

    ``omega`` in rad/s (>= 0); the result is in (m/s)^2/(rad/s) (or (rad/s)^2/(rad/s)) and
    ``int_0^inf Phi d omega = variance``. The one-sided PSD per Hz, as scipy.signal.welch returns
    it (``scaling='density'``), is ``S(f) = 2 pi Phi(2 pi f)``.
    """
    p = params if params is not None else DrydenParams()
    component_index(component)
    k = filter_constants(p)
    V = k['V']
    w = np.asarray(omega, dtype=float)

    def dryden2(T, K):
        x2 = (T * w) ** 2
        return K * K * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2

    if component == 'u':
        return k['K_u'] ** 2 / (1.0 + (k['T_u'] * w) ** 2)
    if component == 'v':
        return dryden2(k['T_v'], k['K_v'])
    if component == 'w':
        return dryden2(k['T_w'], k['K_w'])
    if component == 'p':
        return k['K_p'] ** 2 / (1.0 + (k['T_p'] * w) ** 2)
    if component == 'q':
        return (w / V) ** 2 / (1.0 + (k['T_q'] * w) ** 2) * dryden2(k['T_w'], k['K_w'])
    return (w / V) ** 2 / (1.0 + (k['T_r'] * w) ** 2) * dryden2(k['T_v'], k['K_v'])  # 'r'


def analytic_autocorrelation(component: str, tau, params: DrydenParams | None = None) -> np.ndarray:
    """Normalised autocorrelation of u, v or w at lags tau (s) (frozen turbulence, x = V tau).

    u: ``exp(-V tau / L_u)``; v, w: ``(1 - V tau / (2 L)) exp(-V tau / L)``.
    """
    p = params if params is not None else DrydenParams()
    k = filter_constants(p)
    x = np.abs(np.asarray(tau, dtype=float)) * k['V']
    if component == 'u':
        return np.exp(-x / k['L_u'])
    if component in ('v', 'w'):
        L = k['L_v'] if component == 'v' else k['L_w']
        return (1.0 - x / (2.0 * L)) * np.exp(-x / L)
    raise ValueError(f"component: allowed u, v, w, got {component!r}")


def std_standard_error(component: str, params: DrydenParams, duration: float) -> float:
    """Approximate relative standard error of a sample std over ``duration`` s of one record.

    For a Gaussian process, var(sample variance) ~ 2 int R(tau)^2 dtau / T and
    ``int R^2 dtau = pi int_0^inf Phi(omega)^2 d omega`` (Phi one-sided in omega), so the relative
    error of the std is ``0.5 sqrt(2 pi int Phi^2 / (sigma^4 T))``. For u this is sqrt(L_u/(2 V T)).
    """
    var = analytic_variance(component, params)
    k = filter_constants(params)
    scale = k['V'] / k['L_u']  # split the integral around the slowest corner and the fast ones

    def f(w):
        return float(analytic_psd(component, w, params)) ** 2

    edges = [0.0, 0.01 * scale, scale, 100 * scale, 1e4 * scale, np.inf]
    i2 = sum(scipy.integrate.quad(f, a, b, limit=200)[0] for a, b in zip(edges[:-1], edges[1:]))
    return 0.5 * math.sqrt(2.0 * math.pi * i2 / (var * var * duration))

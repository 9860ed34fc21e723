"""Gain checking shared by the control laws: every law gets its whole gain dict from its caller
(the registry's caller reads the gain set; no law reads a file) and validates it here, with
one-line messages naming the gain."""
from __future__ import annotations

import math

import numpy as np


def check_gain_keys(mode: str, gains: dict, allowed) -> dict:
    """``gains`` as a dict once it names exactly the keys ``allowed`` (one-line errors otherwise).
    A law never fills a gap from a file: the gain set is the caller's (io.config.gain_set)."""
    g = dict(gains or {})
    unknown = sorted(set(g) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {mode} gain(s) {unknown}; allowed: {list(allowed)}")
    missing = sorted(set(allowed) - set(g))
    if missing:
        raise ValueError(f"missing {mode} gain(s) {missing}")
    return g


def attitude_gains(g: dict) -> tuple[float, float]:
    """(rate filter tau in s, max tilt in rad) from the ``rate_filter_tau`` and ``max_tilt_deg``
    gains every cascade controller has, validated with one-line messages."""
    rate_tau = float(g['rate_filter_tau'])
    if not (math.isfinite(rate_tau) and rate_tau >= 0):
        raise ValueError(f"gain 'rate_filter_tau' must be >= 0, got {g['rate_filter_tau']}")
    max_tilt = math.radians(float(g['max_tilt_deg']))
    if not (0 < max_tilt <= math.pi / 2):
        raise ValueError(f"gain 'max_tilt_deg' must be in (0, 90], got {g['max_tilt_deg']}")
    return rate_tau, max_tilt


def check_gain_vector(name: str, value, n: int = 6, positive: bool = True) -> np.ndarray:
    """Validate a gain array: right length, finite, >= 0 (> 0 when ``positive``)."""
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size != n:
        raise ValueError(f"gain '{name}' needs {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"gain '{name}' must be finite, got {arr.tolist()}")
    if np.any(arr < 0) or (positive and np.any(arr <= 0)):
        raise ValueError(f"gain '{name}' must be {'> 0' if positive else '>= 0'}, got {arr.tolist()}")
    return arr

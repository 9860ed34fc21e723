"""Variance-based sensitivity (Sobol indices) over the joint space of the axes. numpy + scipy.

Sample: Saltelli's scheme on a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``, seeded): one
``N x 2D`` draw gives the matrices ``A`` and ``B`` (``N`` rows each, ``D`` factors), and ``AB_i`` is
``A`` with column ``i`` taken from ``B``: ``N (D + 2)`` points in all.

Estimators (Saltelli et al. 2010, Table 2; Jansen 1999), ``V`` the variance of ``f(A)`` and
``f(B)`` together:

- first order ``S_i = mean(f(B) (f(AB_i) - f(A))) / V``
- total ``S_Ti = mean((f(A) - f(AB_i))^2) / (2 V)``

with 95 % percentile-bootstrap intervals over the ``N`` rows (seeded). Checked against the
Ishigami function's analytic indices (test/test_envelope.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def saltelli(d: int, m: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(A, B, [AB_0 .. AB_{d-1}]) in the unit cube, ``N = 2**m`` rows each."""
    from scipy.stats import qmc
    if d < 1 or m < 1:
        raise ValueError(f'saltelli: need d >= 1 factors and m >= 1 (N = 2**m), got d={d}, m={m}')
    x = qmc.Sobol(d=2 * d, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)
    a, b = x[:, :d], x[:, d:]
    ab = []
    for i in range(d):
        m_i = a.copy()
        m_i[:, i] = b[:, i]
        ab.append(m_i)
    return a, b, ab


@dataclass(frozen=True)
class Indices:
    first: np.ndarray           # S_i
    total: np.ndarray           # S_Ti
    first_ci: np.ndarray        # (d, 2)
    total_ci: np.ndarray        # (d, 2)
    variance: float
    n: int


def _point(fa, fb, fab):
    v = np.var(np.concatenate([fa, fb]))
    if not v > 0:
        nan = np.full(len(fab), math.nan)
        return nan, nan, 0.0
    s1 = np.array([np.mean(fb * (f - fa)) for f in fab]) / v
    st = np.array([np.mean((fa - f) ** 2) for f in fab]) / (2 * v)
    return s1, st, float(v)


def indices(fa, fb, fab, n_boot: int = 2000, seed: int = 0) -> Indices:
    """Sobol indices from the outputs at A, B and each AB_i (1-D arrays of N values each); NaN
    when the output does not vary (nothing to apportion)."""
    fa, fb = np.asarray(fa, float), np.asarray(fb, float)
    fab = [np.asarray(f, float) for f in fab]
    s1, st, v = _point(fa, fb, fab)
    rng = np.random.default_rng(seed)
    n = len(fa)
    boots1, bootst = [], []
    for _ in range(n_boot if v > 0 else 0):
        j = rng.integers(0, n, n)
        b1, bt, _ = _point(fa[j], fb[j], [f[j] for f in fab])
        boots1.append(b1)
        bootst.append(bt)

    def ci(boots):
        if not boots:
            return np.full((len(fab), 2), math.nan)
        return np.nanpercentile(np.array(boots), [2.5, 97.5], axis=0).T
    return Indices(s1, st, ci(boots1), ci(bootst), v, n)


def ishigami(x, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """The Ishigami function on ``x`` in [-pi, pi]^3 (rows)."""
    x = np.asarray(x, float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """The analytic (first, total) indices of the Ishigami function."""
    pi4 = math.pi ** 4
    v1 = 0.5 * (1 + b * pi4 / 5) ** 2
    v2 = a * a / 8
    v13 = b * b * math.pi ** 8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v

"""The percentile bootstrap intervals (pure): over seeds (the campaign summaries and the seed claims)
and over tuning instance x evaluation seed (verdicts over tuning instances, analysis.instances)."""
from __future__ import annotations

import math

import numpy as np


def bootstrap_ci(values, statistic=np.median, level: float = 0.95, n_boot: int = 10000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` (a numpy reduction taking ``axis``).

    ``n_boot`` resamples of the same size, drawn with replacement by a PCG64 generator seeded
    with ``seed`` (the same data and seed give the same interval); the interval is the
    ``(1 - level) / 2`` and ``(1 + level) / 2`` percentiles of the resampled statistics.
    Non-finite values are dropped; no value gives (nan, nan), one value (x, x).
    """
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if not 0 < level < 1:
        raise ValueError(f'level must be in (0, 1), got {level}')
    if len(x) == 0:
        return math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), float(x[0])
    rng = np.random.Generator(np.random.PCG64(seed))
    idx = rng.integers(0, len(x), size=(int(n_boot), len(x)))
    stats = statistic(x[idx], axis=1)
    lo, hi = np.percentile(stats, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def _finite(values) -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    return x[np.isfinite(x)]


def hierarchical_resamples(instances, statistic=np.median, n_boot: int = 10000, seed: int = 0) -> np.ndarray:
    """Two-level bootstrap over (tuning instance x evaluation seed): ``(n_boot, n_instances)`` statistics.

    ``instances``: one sequence per tuning instance (e.g. gain sets tuned-s0 ... tuned-s4) of the
    per-evaluation-seed values. Each resample draws the instances with replacement, then within
    each drawn instance its seeds with replacement, and takes ``statistic`` (a numpy reduction
    taking ``axis``) of each drawn instance's resampled values (row ``b``, column ``i``: the
    ``i``-th drawn instance of resample ``b``). Non-finite values are dropped; an instance left
    with no value is dropped too. A PCG64 generator seeded with ``seed``: the same data and seed
    give the same resamples."""
    groups = [g for g in (_finite(v) for v in instances) if len(g)]
    if not groups:
        return np.full((int(n_boot), 0), math.nan)
    rng = np.random.Generator(np.random.PCG64(seed))
    k = len(groups)
    picks = rng.integers(0, k, size=(int(n_boot), k))
    out = np.empty((int(n_boot), k))
    for g, x in enumerate(groups):
        where = picks == g
        m = int(where.sum())
        if m:
            out[where] = statistic(x[rng.integers(0, len(x), size=(m, len(x)))], axis=1)
    return out


def hierarchical_ci(instances, statistic=np.median, level: float = 0.95, n_boot: int = 10000,
                    seed: int = 0) -> tuple[float, float]:
    """Percentile interval of the pooled statistic under the two-level bootstrap: in each resample
    the drawn instances' resampled values are pooled (an instance weighs as many seeds as it has) and
    ``statistic`` (a numpy reduction taking ``axis``) is taken over the pooled values. (nan, nan)
    without data."""
    if not 0 < level < 1:
        raise ValueError(f'level must be in (0, 1), got {level}')
    groups = [g for g in (_finite(v) for v in instances) if len(g)]
    if not groups:
        return math.nan, math.nan
    rng = np.random.Generator(np.random.PCG64(seed))
    k, n = len(groups), max(len(g) for g in groups)
    # instances as rows padded with NaN; a seed is drawn among the instance's own values only
    table = np.full((k, n), np.nan)
    sizes = np.array([len(g) for g in groups])
    for i, g in enumerate(groups):
        table[i, :len(g)] = g
    picks = rng.integers(0, k, size=(int(n_boot), k))
    idx = np.floor(rng.random((int(n_boot), k, n)) * sizes[picks][..., None]).astype(int)
    vals = table[picks[..., None], idx]
    # an instance drawn with fewer seeds than the largest contributes only its own count
    keep = np.arange(n)[None, None, :] < sizes[picks][..., None]
    pooled = np.where(keep, vals, np.nan).reshape(int(n_boot), k * n)
    stats = _nan_reduction(statistic)(pooled, axis=1)
    lo, hi = np.percentile(stats, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def _nan_reduction(statistic):
    """The NaN-ignoring numpy reduction of ``statistic`` (padding is NaN), e.g. np.nanmedian for np.median."""
    known = {np.median: np.nanmedian, np.mean: np.nanmean, np.max: np.nanmax, np.min: np.nanmin}
    if statistic in known:
        return known[statistic]
    return lambda a, axis: np.apply_along_axis(lambda r: statistic(r[np.isfinite(r)]), axis, a)

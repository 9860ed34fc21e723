"""The percentile bootstrap interval of the campaign summaries and the seed claims (pure)."""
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

"""Numbers as people read them (pure): the one formatter of every table, report and verdict."""
from __future__ import annotations

import math
import numbers

import numpy as np


def fmt_sig(v, digits: int = 3, *, strip: bool = False, none: str = '-', nonfinite: str | None = None,
            unit: str = '') -> str:
    """``v`` rounded to ``digits`` significant digits: fixed point from 1e-3 up to 1e4 (up to
    10**digits for more than four digits, so no digit hides in an exponent), scientific outside.
    The aligned tables of ``analysis/tables.py`` keep the trailing zeros, so each column shows its
    precision (``8.20``); everything else passes ``strip=True`` (``8.2``). Ints (numpy's too) as
    they are, bools as ``true``/``false``, numpy floats as floats; ``none`` for None,
    ``nonfinite`` (default: ``nan``/``inf``) for a non-finite float; ``unit`` after a space when
    there is a number."""
    if v is None:
        return none
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, numbers.Integral):
        return f'{int(v)} {unit}'.rstrip()
    if not isinstance(v, numbers.Real):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        return str(v) if nonfinite is None else nonfinite
    if v == 0:
        return f'0 {unit}'.rstrip()
    r = float(f'{v:.{digits - 1}e}')
    a = abs(r)
    if 1e-3 <= a < 10.0 ** max(4, digits):
        decimals = max(0, digits - 1 - math.floor(math.log10(a)))
        s = f'{r:.{decimals}f}'
        if strip and '.' in s:
            s = s.rstrip('0').rstrip('.')
    else:
        s = f'{r:.{digits - 1}e}'
        if strip:
            mant, exp = s.split('e')
            s = (mant.rstrip('0').rstrip('.') if '.' in mant else mant) + 'e' + exp
    return f'{s} {unit}'.rstrip()


def seed_ranges(seeds, empty: str = '-') -> str:
    """Seeds as a report prints them: ``0-19`` for three or more consecutive ones, else listed
    (``1, 3``); ``empty`` when there are none."""
    seeds = list(seeds or [])
    if not seeds:
        return empty
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f'{seeds[0]}-{seeds[-1]}'
    return ', '.join(map(str, seeds))

"""The tuning objective, identical for every mode (docs/tuning.md). Pure: campaign rows in.

Per training run (one scenario, one training seed)::

    J_run = min(PRMSE, PRMSE_CAP_CM)                       tracking, cm (eq. 30)
          + w_effort * effort                              effort: sum over the four inputs of
                                                           100 sqrt(CEE_j / steps) / range_j
                                                           (RMS step change, % of the eq. 28 range)
          + P_BOUND * sum over inputs j of                 the law's OWN command before any clipping:
                (share of steps outside eq. 28             the optimiser's first input (u_raw) for the
                 + mean excess / range_j)                  MPCs, the published command for the others
          + P_DIVERGED * (2 - share of the window flown)   if the run diverged or failed

and the objective is the mean over scenarios of the mean over that scenario's training seeds
(each scenario weighs the same whatever its number of seeds).

The bound term reads the command before the rotor clipping: the applied input can never leave
eq. 28 (the plant clips it), so a term on it is always 0 and blind to constraint handling.
"""
from __future__ import annotations

import math

import numpy as np

from quad_psmc.analysis.metrics import INPUTS
from quad_psmc.core.model import QuadParams

PRMSE_CAP_CM = 1000.0
W_EFFORT = 10.0          # cm per % of range RMS step change (the default; a sensitivity study uses 0 and 30)
EFFORT_WEIGHTS = (0.0, 10.0, 30.0)
P_BOUND = 1000.0         # cm for a run whose command leaves the box on every step, per input
P_DIVERGED = 1.0e4       # cm
#: the metric sections holding the law's own command against eq. 28, the first present is used
RAW_SECTIONS = ('bound_violations_raw', 'bound_violations_cmd')


def _num(v, default=math.nan) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return default
    return x


def _span(span):
    if span is None:
        p = QuadParams()
        span = np.asarray(p.u_max, float) - np.asarray(p.u_min, float)
    return span


def effort(row: dict, span=None) -> float:
    """Sum over inputs of the RMS step change of the command, in % of the input's eq. 28 range."""
    span = _span(span)
    steps = max(_num(row.get('steps'), 0.0), 1.0)
    total = 0.0
    for j, u in enumerate(INPUTS):
        c = _num(row.get(f'cee.{u}'))
        total += 100.0 * math.sqrt(c / steps) / span[j] if math.isfinite(c) and c >= 0 else 100.0
    return total


def bound_parts(row: dict, span=None) -> dict:
    """The law's own command against eq. 28, per input: ``{input: (share of steps outside, mean
    excess / range)}`` and ``'section'``, the metric section read (``bound_violations_raw``: the
    MPCs' pre-clipping input; ``bound_violations_cmd``: the published command). A row with neither
    section, or a non-finite entry, counts as outside on every step by the whole range (1, 1)."""
    span = _span(span)
    section = next((s for s in RAW_SECTIONS if f'{s}.share.{INPUTS[0]}' in row), None)
    out: dict = {'section': section}
    for j, u in enumerate(INPUTS):
        share = _num(row.get(f'{section}.share.{u}')) if section else math.nan
        exc = _num(row.get(f'{section}.mean_excess.{u}')) if section else math.nan
        out[u] = (share if math.isfinite(share) else 1.0, exc / span[j] if math.isfinite(exc) else 1.0)
    return out


def bound_term(row: dict, span=None) -> float:
    """P_BOUND x the sum over inputs of (share of steps outside + mean excess / range)."""
    parts = bound_parts(row, span)
    return P_BOUND * sum(a + b for a, b in (parts[u] for u in INPUTS))


def run_cost(row: dict, duration_s: float, span=None, w_effort: float = W_EFFORT) -> dict:
    """The cost of one training run and its parts (cm)."""
    status = row.get('status')
    prmse = _num(row.get('prmse_cm'))
    parts = {'prmse': min(prmse, PRMSE_CAP_CM) if math.isfinite(prmse) else PRMSE_CAP_CM,
             'effort': w_effort * effort(row, span), 'bound': bound_term(row, span)}
    if status == 'finished':
        parts['diverged'] = 0.0
    else:
        at = _num(row.get('diverged_at_s'), 0.0)
        flown = min(max(at / duration_s, 0.0), 1.0) if status == 'diverged' and math.isfinite(at) else 0.0
        parts['diverged'] = P_DIVERGED * (2.0 - flown)
        parts['effort'] = min(parts['effort'], w_effort * 400.0)
        parts['bound'] = min(parts['bound'], P_BOUND * 8.0)
    parts['total'] = sum(parts.values())
    return parts


def objective(rows, durations: dict, span=None, w_effort: float = W_EFFORT) -> tuple[float, dict]:
    """(J, per-scenario mean cost): the mean over scenarios of the mean over seeds of ``run_cost``."""
    by_scen: dict[str, list[float]] = {}
    for r in rows:
        by_scen.setdefault(r['scenario'], []).append(
            run_cost(r, durations[r['scenario']], span, w_effort)['total'])
    per = {s: float(np.mean(v)) for s, v in by_scen.items()}
    return (float(np.mean(list(per.values()))) if per else math.inf), per


def objective_text(w_effort: float = W_EFFORT) -> str:
    """The objective in one sentence (records, tuned.yaml headers, the report)."""
    return (f'mean over training scenarios of the mean over seeds of min(PRMSE, {PRMSE_CAP_CM:g} cm) '
            f'+ {w_effort:g} x effort (sum over inputs of RMS command step in % of the eq. 28 range) '
            f'+ {P_BOUND:g} x sum over inputs of (share of steps + mean excess / range) of the law\'s own '
            f'command before clipping outside eq. 28 (u_raw for the MPCs) '
            f'+ {P_DIVERGED:g} x (2 - share flown) if diverged or failed (docs/tuning.md)')

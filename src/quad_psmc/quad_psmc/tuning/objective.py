"""The tuning objective, identical for every mode (docs/tuning.md). Pure: campaign rows in.

Per training run (one scenario, one training seed)::

    J_run = min(PRMSE, PRMSE_CAP_CM)                       tracking, cm (eq. 30)
          + W_EFFORT * effort                              effort: sum over the four inputs of
                                                           100 sqrt(CEE_j / steps) / range_j
                                                           (RMS step change, % of the eq. 28 range)
          + P_BOX * share of steps whose APPLIED input is outside eq. 28
          + P_DIVERGED * (1 + share of the window not flown)   if the run diverged or failed

and the objective is the mean over scenarios of the mean over that scenario's training seeds
(each scenario weighs the same whatever its number of seeds).
"""
from __future__ import annotations

import math

import numpy as np

from quad_psmc.analysis.metrics import INPUTS
from quad_psmc.core.model import QuadParams

PRMSE_CAP_CM = 1000.0
W_EFFORT = 10.0          # cm per % of range RMS step change
P_BOX = 1000.0           # cm for a run whose every step leaves the box
P_DIVERGED = 1.0e4       # cm


def _num(v, default=math.nan) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return default
    return x


def effort(row: dict, span=None) -> float:
    """Sum over inputs of the RMS step change of the command, in % of the input's eq. 28 range."""
    if span is None:
        p = QuadParams()
        span = np.asarray(p.u_max, float) - np.asarray(p.u_min, float)
    steps = max(_num(row.get('steps'), 0.0), 1.0)
    total = 0.0
    for j, u in enumerate(INPUTS):
        c = _num(row.get(f'cee.{u}'))
        total += 100.0 * math.sqrt(c / steps) / span[j] if math.isfinite(c) and c >= 0 else 100.0
    return total


def run_cost(row: dict, duration_s: float, span=None) -> dict:
    """The cost of one training run and its parts (cm)."""
    status = row.get('status')
    prmse = _num(row.get('prmse_cm'))
    parts = {'prmse': min(prmse, PRMSE_CAP_CM) if math.isfinite(prmse) else PRMSE_CAP_CM,
             'effort': W_EFFORT * effort(row, span)}
    steps = max(_num(row.get('steps'), 0.0), 1.0)
    out_steps = _num(row.get('bound_violations_applied.any_steps'), 0.0)
    parts['box'] = P_BOX * (out_steps / steps if math.isfinite(out_steps) else 1.0)
    if status == 'finished':
        parts['diverged'] = 0.0
    else:
        at = _num(row.get('diverged_at_s'), 0.0)
        flown = min(max(at / duration_s, 0.0), 1.0) if status == 'diverged' and math.isfinite(at) else 0.0
        parts['diverged'] = P_DIVERGED * (2.0 - flown)
        parts['effort'] = min(parts['effort'], W_EFFORT * 400.0)
    parts['total'] = sum(parts.values())
    return parts


def objective(rows, durations: dict, span=None) -> tuple[float, dict]:
    """(J, per-scenario mean cost): the mean over scenarios of the mean over seeds of ``run_cost``."""
    by_scen: dict[str, list[float]] = {}
    for r in rows:
        by_scen.setdefault(r['scenario'], []).append(run_cost(r, durations[r['scenario']], span)['total'])
    per = {s: float(np.mean(v)) for s, v in by_scen.items()}
    return (float(np.mean(list(per.values()))) if per else math.inf), per

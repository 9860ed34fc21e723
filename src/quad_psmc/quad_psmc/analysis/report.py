"""The paper's study from bags: Table 3, the figures, and its qualitative claims checked against
this run's numbers (``scripts/reproduce_paper.sh`` drives it).

The claims logic is pure: :func:`evaluate_claims` takes metrics dicts (as ``analyze`` produces
them, with ``scenario``, ``mode``, ``gain_set``, ``saturate`` and the disturbance ``phases``) and
returns one verdict per claim with the numbers that decide it. Everything that reads bags or
writes files is in :func:`build`.

``python -m quad_psmc.cli.report build RUNS --out DIR``        analyse RUNS/index.tsv's runs, write DIR/REPORT.md
``python -m quad_psmc.cli.report derive-scenario NAME --out F``  a scenario copy (--quick, --saturate)
``python -m quad_psmc.cli.report watch BAGDIR --total S --pid P``  progress of a run being recorded
"""
from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from quad_psmc.analysis.metrics import INPUTS

# --- the paper's numbers ---------------------------------------------------------------------------
#: Table 3 of the paper (straight line; IBC and SMC from its ref. [28]). The PDF's table is laid
#: out with merged cells; read per controller as four rows (u1..u4) of CSE and CEE and one value
#: of average time, PRMSE and ARMSE. (The reading is checked by the text: NMPC has the smallest
#: CSE on every input, PRMSE < 0.06 cm and ARMSE < 0.09 deg without disturbances.)
PAPER_TABLE3 = {
    'table3_line': {
        'IBC': {'cse': [4.5407e+04, 0.0021, 0.0069, 4.7647e-04],
                'cee': [2.2729e-04, 8.9765e-05, 2.3942e-04, 5.6564e-08],
                'time_ms': 0.8528, 'prmse_cm': 0.0051, 'armse_deg': 0.0718},
        'SMC': {'cse': [4.5407e+04, 0.0074, 0.0457, 5.2894e-04],
                'cee': [2.3160e-04, 9.2390e-04, 0.0022, 5.7366e-08],
                'time_ms': 0.6636, 'prmse_cm': 0.0151, 'armse_deg': 0.0459},
        'NMPC': {'cse': [4.5407e+04, 4.4816e-04, 5.7965e-04, 4.7172e-04],
                 'cee': [2.1768e-04, 1.4897e-05, 1.5780e-05, 5.5041e-08],
                 'time_ms': 16.0, 'prmse_cm': 0.0584, 'armse_deg': 0.0047},
    },
    'table3_line_wind': {
        'IBC': {'cse': [6.0236e+04, 13.2886, 8.1007, 3.3047], 'cee': [2.9813, 1.1165, 0.6525, 0.0016],
                'time_ms': 1.6, 'prmse_cm': 0.8133, 'armse_deg': 1.9414},
        'SMC': {'cse': [6.0241e+04, 30.8017, 21.1184, 3.3084], 'cee': [7.9003, 5.1253, 3.8687, 0.0021],
                'time_ms': 1.5, 'prmse_cm': 0.1470, 'armse_deg': 0.4943},
        'NMPC': {'cse': [6.0191e+04, 0.8102, 0.8088, 3.2275], 'cee': [0.2527, 9.6626e-04, 0.0010, 0.0008],
                 'time_ms': 26.7, 'prmse_cm': 4.6709, 'armse_deg': 1.6334},
    },
}
#: our controller -> the paper's Table 3 row it stands beside (the paper's SMC and IBC are ref.
#: [28]'s: our `smc` (continuous SMC, boundary layer) and `ibc` (integral backstepping) are their
#: counterparts; DSMC is compared with SMC too). PSMC is not in Table 3.
PAPER_COUNTERPART = {'smc': 'SMC', 'ibc': 'IBC', 'nmpc': 'NMPC', 'dsmc': 'SMC'}

SCENARIOS = ('case1_figure8', 'case2_square_wind', 'case3_helix_mismatch', 'table3_line', 'table3_line_wind')
CONTROLLERS = ('dsmc', 'dsmc-sat', 'smc', 'ibc', 'nmpc', 'psmc')
PAPER_CONTROLLERS = ('dsmc', 'nmpc', 'psmc')
FIGURE_KINDS = ('tracking', 'inputs', 'path3d', 'error', 'wind')

# --- criteria (what "holds" means; stated in the report) -------------------------------------------
SETTLE_BY_S = 10.0          # case 1 "tracks": error < settle_tol_m (0.1 m) from 10 s (half a figure) on
WIND_TRACK_TOL_M = 0.2      # "tracks under wind": max error during the gusts below half the paper's 0.4 m
NMPC_DEVIATION_M = (0.2, 0.8)  # "deviates up to 0.4 m": the max error during the gusts within a factor 2
SAT_FACTOR = 1.5            # "DSMC with saturation deviates": 1.5 x unsaturated DSMC's max error, and > tol
BOUND_TOL = 1e-3            # an input exceeds its bound by more than 0.1 % of its range (solver tolerances)
TABLE3_PRMSE_CM, TABLE3_ARMSE_DEG = 0.06, 0.09
DIVERGED_M = 10.0           # a max position error beyond this is a diverged run


def u_span():
    from quad_psmc.core.model import QuadParams
    p = QuadParams()
    return (np.asarray(p.u_max, float) - np.asarray(p.u_min, float)).tolist()


def controller_of(m: dict) -> str:
    mode = m.get('mode') or '?'
    return f'{mode}-sat' if mode == 'dsmc' and m.get('saturate') else str(mode)


def figure_name(scenario: str, gain_set: str, kind: str) -> str:
    return f'figures/{scenario}-{gain_set}-{kind}.png'


# --- the claims (pure) ------------------------------------------------------------------------------
def _pick(runs, scenario, controller, gain_set):
    for m in runs:
        if m.get('scenario') == scenario and controller_of(m) == controller and m.get('gain_set') == gain_set:
            return m
    return None


def _usable(m) -> bool:
    return m is not None and 'error' not in m and 'steps' in m


def _finished(m) -> bool:
    return m.get('run_status', 'finished') == 'finished'


def _diverged(m) -> bool:
    e = m.get('max_position_error_m')
    return (not _finished(m)) or e is None or not math.isfinite(e) or e > DIVERGED_M


def _phase(m, name) -> dict | None:
    return (m.get('phases') or {}).get(name)


def _status_note(m) -> str:
    if not _finished(m):
        return f" (run ended: {m.get('run_status')})"
    return ' (diverged)' if _diverged(m) else ''


def _trivial(m) -> str:
    """A caveat for claims about exceeded limits decided on a diverged run."""
    return (' Trivially so: the run diverged, and a diverging loop exceeds every limit; the paper describes a '
            'DSMC that tracks.') if _diverged(m) else ''


def _f(v, unit='', digits=3):
    if v is None:
        return 'n/a'
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    a = abs(v)
    s = f'{v:.{digits}g}' if (a >= 1e-3 and a < 1e5) or v == 0 else f'{v:.2e}'
    return f'{s} {unit}'.rstrip()


def _exceeds(m, key='bound_violations_cmd', span=None):
    """Per input: (worst excess, steps) when it exceeds its bound by more than BOUND_TOL of its range."""
    bv = m.get(key) or {}
    span = span or u_span()
    worst = bv.get('worst_excess') or [0.0] * 4
    count = bv.get('count') or [0] * 4
    return [(float(worst[j]), int(count[j])) if worst[j] > BOUND_TOL * span[j] else None for j in range(4)]


def _missing(runs, scenario, controllers, gain_set):
    out = []
    for c in controllers:
        m = _pick(runs, scenario, c, gain_set)
        if m is None:
            out.append(f'{c} not run')
        elif not _usable(m):
            out.append(f"{c} run failed ({m.get('error', 'no metrics')})")
    return out


def _claim(cid, text, paper, figures, criterion):
    return {'id': cid, 'claim': text, 'paper': paper, 'figures': figures, 'criterion': criterion,
            'verdict': 'not tested', 'evidence': ''}


def _settle(m):
    return m.get('settle_time_s')


def evaluate_claims(runs: list[dict], gain_set: str, span=None) -> list[dict]:
    """Every claim of the paper checked on ``runs`` (metrics dicts) of one gain set.

    Verdicts: 'holds', 'does not hold', or 'not tested' (a run it needs is missing or failed).
    A claim about several controllers is decided on those that ran; ``evidence`` names the
    others."""
    span = span or u_span()
    g = gain_set
    F = lambda scen, *kinds: [figure_name(scen, g, k) for k in kinds]  # noqa: E731
    claims = []

    def done(c, verdict, evidence, missing=()):
        c['verdict'] = verdict
        c['evidence'] = (evidence + (f" Not included: {'; '.join(missing)}." if missing else '')).strip()
        claims.append(c)

    def usable(scen, ctrl):
        m = _pick(runs, scen, ctrl, g)
        return m if _usable(m) else None

    # 1. DSMC exceeds the pitch and yaw torque limits in case 1
    c = _claim('dsmc_torque_limits_case1', 'DSMC exceeds the pitch and yaw torque limits in case 1',
               'Sec. 3.1, Fig. 3(g)-(h)', F('case1_figure8', 'inputs'),
               f'commanded tau_y and tau_z both beyond their eq. 28 bounds by more than {BOUND_TOL:.1%} of the range')
    m = usable('case1_figure8', 'dsmc')
    if m is None:
        done(c, 'not tested', '', _missing(runs, 'case1_figure8', ['dsmc'], g))
    else:
        ex = _exceeds(m, span=span)
        parts = [f'{INPUTS[j]}: ' + ('within bounds' if ex[j] is None else
                                     f'{ex[j][1]} steps over, worst excess {_f(ex[j][0])}') for j in (2, 3)]
        done(c, 'holds' if ex[2] and ex[3] else 'does not hold',
             f"DSMC commanded {'; '.join(parts)}{_status_note(m)}.{_trivial(m)}")

    # 2. all controllers track the figure-8 (case 1)
    c = _claim('all_track_case1', 'All controllers track the figure-8 (case 1)', 'Sec. 3.1, Fig. 3(a)-(d), (i)',
               F('case1_figure8', 'tracking', 'path3d', 'error'),
               f'each controller\'s position error stays below the settling tolerance (0.1 m) from '
               f't = {SETTLE_BY_S:g} s to the end')
    present = [(k, usable('case1_figure8', k)) for k in PAPER_CONTROLLERS]
    present = [(k, m) for k, m in present if m is not None]
    miss = _missing(runs, 'case1_figure8', PAPER_CONTROLLERS, g)
    if not present:
        done(c, 'not tested', '', miss)
    else:
        ok = {k: (_settle(m) is not None and _settle(m) <= SETTLE_BY_S and not _diverged(m)) for k, m in present}
        ev = '; '.join(f"{k}: settled at {_f(_settle(m), 's')}, PRMSE {_f(m.get('prmse_cm'), 'cm')}{_status_note(m)}"
                       for k, m in present)
        done(c, 'holds' if all(ok.values()) else 'does not hold', ev + '.', miss)

    # 3. NMPC deviates up to 0.4 m under wind (case 2)
    lo, hi = NMPC_DEVIATION_M
    c = _claim('nmpc_wind_deviation_case2', 'NMPC deviates up to 0.4 m under wind (case 2)',
               'Sec. 3.2, Fig. 5(a)-(b)', F('case2_square_wind', 'tracking', 'error', 'wind'),
               f'NMPC\'s max position error during the gusts between {lo:g} and {hi:g} m (0.4 m within a factor 2)')
    m = usable('case2_square_wind', 'nmpc')
    if m is None:
        done(c, 'not tested', '', _missing(runs, 'case2_square_wind', ['nmpc'], g))
    else:
        ph = _phase(m, 'wind') or {}
        e = ph.get('max_position_error_m')
        ax = ph.get('position_error_max_axis_m') or [None] * 3
        verdict = 'holds' if e is not None and lo <= e <= hi else 'does not hold'
        done(c, verdict, f"NMPC max error during the gusts {_f(e, 'm')} (x {_f(ax[0], 'm')}, y {_f(ax[1], 'm')})"
                         f"{_status_note(m)}.")

    # 4. DSMC and PSMC track under wind (case 2)
    c = _claim('dsmc_psmc_track_wind_case2', 'DSMC and PSMC track under wind (case 2)', 'Sec. 3.2, Fig. 5(a)-(d), (i)',
               F('case2_square_wind', 'tracking', 'path3d', 'error'),
               f'max position error during the gusts below {WIND_TRACK_TOL_M:g} m (half the 0.4 m the paper calls '
               'a failure) for each, and no divergence')
    present = [(k, usable('case2_square_wind', k)) for k in ('dsmc', 'psmc')]
    present = [(k, m) for k, m in present if m is not None]
    miss = _missing(runs, 'case2_square_wind', ('dsmc', 'psmc'), g)
    if not present:
        done(c, 'not tested', '', miss)
    else:
        errs = {k: (_phase(m, 'wind') or {}).get('max_position_error_m') for k, m in present}
        ok = all(errs[k] is not None and errs[k] < WIND_TRACK_TOL_M and not _diverged(m) for k, m in present)
        nm = usable('case2_square_wind', 'nmpc')
        ev = '; '.join(f"{k}: max error during the gusts {_f(errs[k], 'm')}{_status_note(m)}" for k, m in present)
        if nm is not None:
            ev += f"; for comparison nmpc: {_f((_phase(nm, 'wind') or {}).get('max_position_error_m'), 'm')}"
        done(c, 'holds' if ok else 'does not hold', ev + '.', miss)

    # 5. PSMC keeps its inputs within bounds (all cases)
    c = _claim('psmc_within_bounds', 'PSMC keeps its inputs within bounds (all cases)',
               'Sec. 3.2-3.3, Figs. 3(e)-(h), 5(e)-(h), 6(e)-(h)',
               [figure_name(s, g, 'inputs') for s in SCENARIOS[:3]],
               f'in every scenario run, PSMC\'s commanded input never beyond eq. 28 by more than {BOUND_TOL:.1%} '
               'of the range')
    present = [(s, usable(s, 'psmc')) for s in SCENARIOS]
    present = [(s, m) for s, m in present if m is not None]
    miss = [f'{s}: {x}' for s in SCENARIOS for x in _missing(runs, s, ['psmc'], g)]
    if not present:
        done(c, 'not tested', '', miss)
    else:
        bad = []
        for s, m in present:
            ex = _exceeds(m, span=span)
            bad += [f'{s} {INPUTS[j]} {ex[j][1]} steps (worst {_f(ex[j][0])})' for j in range(4) if ex[j]]
        done(c, 'holds' if not bad else 'does not hold',
             (f"within bounds in all {len(present)} scenarios run" if not bad else 'exceeded: ' + '; '.join(bad)) + '.',
             miss)

    # 6. DSMC with saturation deviates under wind (case 2)
    c = _claim('dsmc_sat_deviates_wind_case2', 'DSMC with saturation deviates under wind (case 2)',
               'Sec. 3.2, Fig. 5(a)-(d) (dash-dotted)', F('case2_square_wind', 'tracking', 'error'),
               f'saturated DSMC\'s max position error at least {SAT_FACTOR:g} x the unsaturated DSMC\'s and above '
               f'{WIND_TRACK_TOL_M:g} m (or it diverges)')
    ms, mu = usable('case2_square_wind', 'dsmc-sat'), usable('case2_square_wind', 'dsmc')
    if ms is None or mu is None:
        done(c, 'not tested', '', _missing(runs, 'case2_square_wind', ['dsmc-sat', 'dsmc'], g))
    else:
        es, eu = ms.get('max_position_error_m'), mu.get('max_position_error_m')
        deviates = _diverged(ms) or (es is not None and eu is not None and es >= SAT_FACTOR * eu
                                     and es > WIND_TRACK_TOL_M)
        ev = (f"max position error: saturated {_f(es, 'm')}{_status_note(ms)}, unsaturated {_f(eu, 'm')}"
              f"{_status_note(mu)} (ratio {_f(es / eu if es is not None and eu else None)}).")
        if _diverged(mu):
            ev += ' The unsaturated DSMC diverges too, so saturation is not what makes it deviate.'
        done(c, 'holds' if deviates and not _diverged(mu) else 'does not hold', ev)

    # 7. DSMC exceeds input limits under mismatch (case 3)
    c = _claim('dsmc_limits_mismatch_case3', 'DSMC exceeds the input limits under model mismatch (case 3)',
               'Sec. 3.3, Fig. 6(e)-(h)', F('case3_helix_mismatch', 'inputs'),
               'DSMC\'s commanded input beyond eq. 28 (more than 0.1 % of the range) on some input during the '
               'mass/inertia variation')
    m = usable('case3_helix_mismatch', 'dsmc')
    if m is None:
        done(c, 'not tested', '', _missing(runs, 'case3_helix_mismatch', ['dsmc'], g))
    else:
        ph = _phase(m, 'mass_variation')
        if ph is None or 'bound_violations_cmd' not in ph:
            done(c, 'not tested', 'the run has no mass-variation window (scenario.yaml missing?).')
        else:
            ex = _exceeds(ph, span=span)
            du = _phase(m, 'input_disturbance')
            exd = _exceeds(du, span=span) if du and 'bound_violations_cmd' in du else [None] * 4
            desc = lambda ex: ', '.join(f'{INPUTS[j]} {ex[j][1]} steps' for j in range(4) if ex[j]) or 'none'  # noqa: E731
            done(c, 'holds' if any(ex) else 'does not hold',
                 f'exceeding inputs during the mass/inertia variation: {desc(ex)}; during the input disturbance '
                 f'du: {desc(exd)}{_status_note(m)}.{_trivial(m)}')

    # 8. NMPC has the lowest control effort (CEE)
    c = _claim('nmpc_lowest_cee', 'NMPC has the lowest control effort (CEE)', 'Sec. 3 (Table 3), Sec. 3.2',
               [figure_name(s, g, 'inputs') for s in ('table3_line', 'table3_line_wind', 'case2_square_wind')],
               'in every scenario where NMPC and DSMC or PSMC ran, NMPC\'s CEE is the lowest on each of the four '
               'inputs')
    pairs, lost = 0, []
    for s in SCENARIOS:
        nm = usable(s, 'nmpc')
        others = [(k, usable(s, k)) for k in ('dsmc', 'psmc')]
        others = [(k, o) for k, o in others if o is not None and o.get('cee')]
        if nm is None or not nm.get('cee') or not others:
            continue
        for j in range(4):
            pairs += 1
            best = min(others, key=lambda ko: ko[1]['cee'][j])
            if not nm['cee'][j] <= best[1]['cee'][j]:
                lost.append(f"{s} {INPUTS[j]}: {best[0]} {_f(best[1]['cee'][j])} < nmpc {_f(nm['cee'][j])}")
    if not pairs:
        done(c, 'not tested', 'needs NMPC and DSMC or PSMC in the same scenario.',
             [f'{s}: {x}' for s in SCENARIOS for x in _missing(runs, s, ['nmpc'], g)])
    else:
        done(c, 'holds' if not lost else 'does not hold',
             f'NMPC lowest in {pairs - len(lost)} of {pairs} (scenario, input) pairs'
             + (f"; exceptions: {'; '.join(lost[:8])}{' ...' if len(lost) > 8 else ''}" if lost else '') + '.')

    # 9. PSMC tracks best under mismatch (case 3)
    c = _claim('psmc_best_mismatch_case3', 'PSMC tracks best under model mismatch (case 3)', 'Sec. 3.3, Fig. 6(a)-(d)',
               F('case3_helix_mismatch', 'tracking', 'error'),
               'PSMC\'s PRMSE over the run is the lowest of the controllers run (DSMC, NMPC)')
    ps = usable('case3_helix_mismatch', 'psmc')
    others = [(k, usable('case3_helix_mismatch', k)) for k in ('dsmc', 'nmpc')]
    others = [(k, o) for k, o in others if o is not None]
    miss = _missing(runs, 'case3_helix_mismatch', ('psmc', 'dsmc', 'nmpc'), g)
    if ps is None or not others:
        done(c, 'not tested', '', miss)
    else:
        p = ps.get('prmse_cm', math.inf)
        holds = all(p < o.get('prmse_cm', math.inf) for _, o in others) and not _diverged(ps)
        done(c, 'holds' if holds else 'does not hold',
             '; '.join(f"{k}: PRMSE {_f(o.get('prmse_cm'), 'cm')}{_status_note(o)}"
                       for k, o in [('psmc', ps)] + others) + '.', miss)

    # 10. Table 3 nominal: small errors for every controller
    c = _claim('table3_nominal_small_errors',
               f'Without disturbances every controller tracks the line with PRMSE < {TABLE3_PRMSE_CM:g} cm and '
               f'ARMSE < {TABLE3_ARMSE_DEG:g} deg', 'Sec. 3, Table 3', F('table3_line', 'tracking', 'error'),
               'PRMSE and ARMSE of each controller run on table3_line below those values')
    present = [(k, usable('table3_line', k)) for k in PAPER_CONTROLLERS]
    present = [(k, m) for k, m in present if m is not None]
    miss = _missing(runs, 'table3_line', PAPER_CONTROLLERS, g)
    if not present:
        done(c, 'not tested', '', miss)
    else:
        ok = all(m.get('prmse_cm', math.inf) < TABLE3_PRMSE_CM and m.get('armse_deg', math.inf) < TABLE3_ARMSE_DEG
                 for _, m in present)
        done(c, 'holds' if ok else 'does not hold',
             '; '.join(f"{k}: PRMSE {_f(m.get('prmse_cm'), 'cm')}, ARMSE {_f(m.get('armse_deg'), 'deg')}"
                       f"{_status_note(m)}" for k, m in present) + '.', miss)

    # 11. Table 3 with disturbances: SMC (here DSMC) tracks better than NMPC
    c = _claim('table3_wind_smc_better', 'With disturbances the sliding mode controller tracks better than NMPC '
               '(lower PRMSE and ARMSE)', 'Sec. 3, Table 3', F('table3_line_wind', 'tracking', 'error'),
               'DSMC\'s PRMSE and ARMSE below NMPC\'s on table3_line_wind (the paper\'s SMC is ref. [28]\'s)')
    d, n = usable('table3_line_wind', 'dsmc'), usable('table3_line_wind', 'nmpc')
    if d is None or n is None:
        done(c, 'not tested', '', _missing(runs, 'table3_line_wind', ['dsmc', 'nmpc'], g))
    else:
        ok = d.get('prmse_cm', math.inf) < n.get('prmse_cm', math.inf) and \
            d.get('armse_deg', math.inf) < n.get('armse_deg', math.inf)
        done(c, 'holds' if ok else 'does not hold',
             f"dsmc: PRMSE {_f(d.get('prmse_cm'), 'cm')}, ARMSE {_f(d.get('armse_deg'), 'deg')}; nmpc: PRMSE "
             f"{_f(n.get('prmse_cm'), 'cm')}, ARMSE {_f(n.get('armse_deg'), 'deg')}.")

    # 12. NMPC has the highest computational burden
    c = _claim('nmpc_slowest', 'NMPC has a higher computational burden than the sliding mode controller',
               'Sec. 3, Table 3', [], 'NMPC\'s mean compute time per step above DSMC\'s in each Table 3 scenario')
    rows, ok = [], True
    for s in ('table3_line', 'table3_line_wind'):
        d, n = usable(s, 'dsmc'), usable(s, 'nmpc')
        if d is None or n is None or 'compute_time_ms' not in d or 'compute_time_ms' not in n:
            continue
        td, tn = d['compute_time_ms']['mean'], n['compute_time_ms']['mean']
        ok &= tn > td
        rows.append(f"{s}: nmpc {_f(tn, 'ms')}, dsmc {_f(td, 'ms')}")
    if not rows:
        done(c, 'not tested', 'needs DSMC and NMPC on a Table 3 scenario.')
    else:
        done(c, 'holds' if ok else 'does not hold', '; '.join(rows) + '.')

    # 13. DSMC and PSMC respond faster than NMPC (case 1)
    c = _claim('faster_response_case1', 'DSMC and PSMC respond faster than NMPC (case 1)', 'Sec. 3.1, Fig. 3(a)-(d)',
               F('case1_figure8', 'error'), 'settling time (error below 0.1 m for good) of DSMC and PSMC below NMPC\'s')
    n = usable('case1_figure8', 'nmpc')
    present = [(k, usable('case1_figure8', k)) for k in ('dsmc', 'psmc')]
    present = [(k, m) for k, m in present if m is not None]
    miss = _missing(runs, 'case1_figure8', ('dsmc', 'psmc', 'nmpc'), g)
    if n is None or not present:
        done(c, 'not tested', '', miss)
    else:
        tn = _settle(n) if _settle(n) is not None else math.inf
        ok = all(_settle(m) is not None and _settle(m) < tn for _, m in present)
        done(c, 'holds' if ok else 'does not hold',
             '; '.join(f"{k}: settled at {_f(_settle(m), 's')}" for k, m in present + [('nmpc', n)]) + '.', miss)

    # 14. PSMC has less chattering than DSMC under wind (case 2)
    c = _claim('psmc_less_chattering_case2', 'PSMC chatters less than DSMC under wind (case 2)',
               'Sec. 3.2, Fig. 5(e)-(h)', F('case2_square_wind', 'inputs'),
               'PSMC\'s CEE during the gusts below DSMC\'s on each of the four inputs')
    p, d = usable('case2_square_wind', 'psmc'), usable('case2_square_wind', 'dsmc')
    pp, dp = (_phase(p, 'wind') if p else None), (_phase(d, 'wind') if d else None)
    if not (pp and dp and pp.get('cee') and dp.get('cee')):
        done(c, 'not tested', '', _missing(runs, 'case2_square_wind', ['psmc', 'dsmc'], g))
    else:
        lower = [pp['cee'][j] < dp['cee'][j] for j in range(4)]
        done(c, 'holds' if all(lower) else 'does not hold',
             '; '.join(f"{INPUTS[j]}: psmc {_f(pp['cee'][j])} vs dsmc {_f(dp['cee'][j])}" for j in range(4)) + '.')

    # 15. DSMC exceeds the control limits under wind (case 2)
    c = _claim('dsmc_limits_wind_case2', 'DSMC exceeds the roll/pitch torque limits under wind (case 2)',
               'Sec. 3.2, Fig. 5(f)-(g)', F('case2_square_wind', 'inputs'),
               'DSMC\'s commanded tau_x or tau_y beyond eq. 28 (more than 0.1 % of the range) during the gusts')
    d = usable('case2_square_wind', 'dsmc')
    ph = _phase(d, 'wind') if d else None
    if ph is None or 'bound_violations_cmd' not in ph:
        done(c, 'not tested', '', _missing(runs, 'case2_square_wind', ['dsmc'], g))
    else:
        ex = _exceeds(ph, span=span)
        done(c, 'holds' if ex[1] or ex[2] else 'does not hold',
             f"during the gusts: tau_x {'within bounds' if not ex[1] else f'{ex[1][1]} steps over'}, "
             f"tau_y {'within bounds' if not ex[2] else f'{ex[2][1]} steps over'}; "
             f"worst |tau_x|, |tau_y| excess {_f((ph['bound_violations_cmd']['worst_excess'] or [0] * 4)[1])}, "
             f"{_f((ph['bound_violations_cmd']['worst_excess'] or [0] * 4)[2])}{_status_note(d)}.{_trivial(d)}")
    return claims


# --- tables (pure) ----------------------------------------------------------------------------------
def table3_markdown(runs: list[dict], gain_set: str) -> str:
    """Table 3 layout: per scenario and controller four input rows (CSE, CEE) and the scalars on
    the first; the paper's numbers beside ours where a counterpart exists."""
    lines = []
    for scen, title in (('table3_line', 'without disturbances'), ('table3_line_wind', 'with disturbances')):
        lines += [f'**{title}** (`{scen}`, gains `{gain_set}`)', '',
                  '| controller | input | CSE | CSE paper | CEE | CEE paper | avg time ms | paper | PRMSE cm | paper '
                  '| ARMSE deg | paper |', '|---|---|---|---|---|---|---|---|---|---|---|---|']
        paper = PAPER_TABLE3[scen]
        shown = set()
        for ctrl in CONTROLLERS:
            m = _pick(runs, scen, ctrl, gain_set)
            if not _usable(m):
                continue
            pc = PAPER_COUNTERPART.get(ctrl)
            p = paper.get(pc) if pc else None
            if pc:
                shown.add(pc)
            name = ctrl + (f' (paper: {pc})' if pc else '') + _status_note(m)
            for j in range(4):
                first = j == 0
                t = (m.get('compute_time_ms') or {}).get('mean')
                lines.append('| ' + ' | '.join([
                    name if first else '', INPUTS[j], _f((m.get('cse') or [None] * 4)[j], digits=4),
                    _f(p['cse'][j], digits=5) if p else '—', _f((m.get('cee') or [None] * 4)[j], digits=4),
                    _f(p['cee'][j], digits=5) if p else '—',
                    _f(t) if first else '', (_f(p['time_ms']) if p else '—') if first else '',
                    _f(m.get('prmse_cm'), digits=4) if first else '',
                    (_f(p['prmse_cm']) if p else '—') if first else '',
                    _f(m.get('armse_deg'), digits=4) if first else '',
                    (_f(p['armse_deg']) if p else '—') if first else '']) + ' |')
        for pc in ('IBC', 'SMC', 'NMPC'):
            if pc in shown:
                continue
            p = paper[pc]
            for j in range(4):
                first = j == 0
                lines.append('| ' + ' | '.join([
                    f'{pc} (paper only)' if first else '', INPUTS[j], '—', _f(p['cse'][j], digits=5), '—',
                    _f(p['cee'][j], digits=5), '—' if first else '', _f(p['time_ms']) if first else '',
                    '—' if first else '', _f(p['prmse_cm']) if first else '', '—' if first else '',
                    _f(p['armse_deg']) if first else '']) + ' |')
        lines.append('')
    return '\n'.join(lines)


def summary_markdown(runs: list[dict], gain_set: str) -> str:
    head = ('| scenario | controller | status | PRMSE cm | ARMSE deg | max err m | settle s | max err in window m '
            '| CEE T | CEE tau_x | CEE tau_y | CEE tau_z | cmd over bounds (steps) | t mean ms | t p99 ms '
            '| fallbacks |')
    lines = [head, '|' + '---|' * (head.count('|') - 1)]
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            m = _pick(runs, scen, ctrl, gain_set)
            if m is None:
                continue
            if not _usable(m):
                lines.append(f"| {scen} | {ctrl} | failed: {m.get('error', '?')} |" + ' |' * 13)
                continue
            phases = m.get('phases') or {}
            win = '; '.join(f"{k.split('_')[0]} {_f(v.get('max_position_error_m'))}" for k, v in phases.items()
                            if 'max_position_error_m' in v) or '—'
            cee = m.get('cee') or [None] * 4
            tm = m.get('compute_time_ms') or {}
            bv = (m.get('bound_violations_cmd') or {}).get('any_steps')
            status = m.get('run_status', '—') + (' (diverged)' if _finished(m) and _diverged(m) else '')
            lines.append('| ' + ' | '.join([scen, ctrl, status, _f(m.get('prmse_cm'), digits=4),
                                            _f(m.get('armse_deg'), digits=4), _f(m.get('max_position_error_m')),
                                            _f(m.get('settle_time_s')), win] + [_f(x) for x in cee] +
                                           [str(bv) if bv is not None else '—', _f(tm.get('mean')), _f(tm.get('p99')),
                                            str(m.get('fallbacks', '—'))]) + ' |')
    return '\n'.join(lines)


def claims_markdown(claims: list[dict]) -> str:
    mark = {'holds': '**holds**', 'does not hold': '**does not hold**', 'not tested': 'not tested'}
    lines = ['| # | claim (paper) | verdict | numbers | criterion | figures |', '|---|---|---|---|---|---|']
    for i, c in enumerate(claims, 1):
        figs = ', '.join(f'[{Path(f).stem.split("-")[-1]}]({f})' for f in c['figures']) or '—'
        lines.append(f"| {i} | {c['claim']} ({c['paper']}) | {mark[c['verdict']]} | {c['evidence']} | "
                     f"{c['criterion']} | {figs} |")
    return '\n'.join(lines)


def table3_disagreements(runs: list[dict], gain_set: str, factor: float = 3.0) -> list[str]:
    """Table 3 cells where ours and the paper's differ by more than ``factor``."""
    out = []
    for scen in ('table3_line', 'table3_line_wind'):
        for ctrl, pc in PAPER_COUNTERPART.items():
            m = _pick(runs, scen, ctrl, gain_set)
            if not _usable(m):
                continue
            p = PAPER_TABLE3[scen][pc]
            cells = [('PRMSE', m.get('prmse_cm'), p['prmse_cm'], 'cm'),
                     ('ARMSE', m.get('armse_deg'), p['armse_deg'], 'deg'),
                     ('avg time', (m.get('compute_time_ms') or {}).get('mean'), p['time_ms'], 'ms')]
            cells += [(f'CEE {INPUTS[j]}', (m.get('cee') or [None] * 4)[j], p['cee'][j], '') for j in range(4)]
            for name, ours, theirs, unit in cells:
                if ours is None or not math.isfinite(ours) or theirs <= 0:
                    continue
                r = ours / theirs if theirs else math.inf
                if r > factor or r < 1 / factor:
                    out.append(f'{scen}, {ctrl} vs paper {pc}: {name} {_f(ours, unit)} vs {_f(theirs, unit)} '
                               f'({_f(r)} x)')
    return out


# --- scenario copies ----------------------------------------------------------------------------------
QUICK_FACTOR = 0.3


def derived_scenario(raw: dict, quick: bool = False, saturate: bool = False) -> dict:
    """A scenario file's contents shortened for a smoke run (``quick``: duration and disturbance
    windows scaled by QUICK_FACTOR; trajectories unchanged) and/or with DSMC saturation (pure)."""
    s = json.loads(json.dumps(raw))
    if quick:
        q = QUICK_FACTOR
        s['duration'] = round(float(s['duration']) * q, 2)
        w = s.get('wind')
        if isinstance(w, dict) and 't_on' in w and 't_off' in w:
            w['t_on'], w['t_off'] = round(w['t_on'] * q, 2), round(w['t_off'] * q, 2)
            if 'ramp_time' in w:
                w['ramp_time'] = round(min(float(w['ramp_time']), (w['t_off'] - w['t_on']) / 4), 2)
        u = s.get('uncertainty')
        if isinstance(u, dict):
            for k in ('mass_window', 'du_window'):
                if k in u:
                    u[k] = [round(x * q, 2) for x in u[k]]
        s['description'] = f"{s.get('description', '')} [quick: times x{q:g}]".strip()
    if saturate:
        ctrl = s.setdefault('controller', {}) or {}
        s['controller'] = ctrl
        ctrl['dsmc'] = dict(ctrl.get('dsmc') or {}, saturate=True)
        s['description'] = f"{s.get('description', '')} [DSMC with saturation]".strip()
    return s


def write_derived_scenario(name: str, out: Path, quick=False, saturate=False) -> Path:
    import yaml

    from quad_psmc.io.config import read_yaml
    from quad_psmc.io.scenario import load_scenario, scenario_path
    raw = read_yaml(scenario_path(name))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(derived_scenario(raw, quick, saturate), sort_keys=False))
    load_scenario(str(out))   # validates; one-line ConfigError otherwise
    return out


# --- building the report (I/O) ----------------------------------------------------------------------
def read_index(runs_dir: Path) -> list[dict]:
    f = runs_dir / 'index.tsv'
    if not f.is_file():
        raise FileNotFoundError(f'{f}: no run index (written by scripts/reproduce_paper.sh)')
    with f.open() as fh:
        return list(csv.DictReader(fh, delimiter='\t'))


def _git_rev(root: Path) -> str:
    try:
        r = subprocess.run(['git', '-C', str(root), 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
                           timeout=5)
        dirty = subprocess.run(['git', '-C', str(root), 'status', '--porcelain', '--untracked-files=no'],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return r.stdout.strip() + (' (with uncommitted changes)' if dirty else '') if r.returncode == 0 else 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def build(runs_dir: Path, out: Path, quick: bool = False, log=print) -> Path:
    """Analyse the runs of ``runs_dir/index.tsv``; write ``out``/REPORT.md, figures/, metrics.json."""
    from quad_psmc.analysis.analyze import load_run
    from quad_psmc.io.bag_reader import BagError
    from quad_psmc.analysis.plots import plot_runs
    runs_dir, out = Path(runs_dir), Path(out)
    index = read_index(runs_dir)
    (out / 'figures').mkdir(parents=True, exist_ok=True)
    loaded, metrics = {}, []
    for row in index:
        d = Path(row['run_dir'])
        if not d.is_absolute():
            d = runs_dir / d
        ident = {'scenario': row['scenario'], 'mode': row['mode'], 'gain_set': row['gain_set'],
                 'saturate': row.get('controller') == 'dsmc-sat', 'run': d.name}
        if row['status'] == 'skipped':
            continue
        if not (d / 'bag').exists():
            metrics.append({**ident, 'error': row.get('message') or 'no bag'})
            continue
        try:
            run = load_run(d / 'bag')
        except BagError as exc:
            metrics.append({**ident, 'error': str(exc)})
            continue
        m = run.metrics
        m.setdefault('gain_set', row['gain_set'])
        m['run'] = d.name
        m['wall_s'] = float(row['wall_s']) if row.get('wall_s') else None
        m['exit_status'] = int(row['exit_status']) if row.get('exit_status', '').strip().lstrip('-').isdigit() else None
        loaded[(m.get('scenario'), m.get('gain_set'), controller_of(m))] = run
        metrics.append(m)
    gain_sets = list(dict.fromkeys(r['gain_set'] for r in index if r['status'] != 'skipped'))
    figures = {}
    for g in gain_sets:
        for scen in SCENARIOS:
            runs = [loaded[(scen, g, c)] for c in CONTROLLERS if (scen, g, c) in loaded]
            if runs:
                files = plot_runs(runs, out / 'figures', prefix=f'{scen}-{g}-')
                figures[(scen, g)] = [f.relative_to(out).as_posix() for f in files]
                log(f'figures: {scen} ({g}): {len(files)} files')
    claims = {g: evaluate_claims(metrics, g) for g in gain_sets}
    (out / 'metrics.json').write_text(json.dumps({'runs': metrics, 'claims': claims}, indent=1, default=str) + '\n')
    notes = (runs_dir / 'notes.txt').read_text().strip().splitlines() if (runs_dir / 'notes.txt').is_file() else []
    text = report_markdown(metrics, claims, figures, index, notes, quick=quick, root=Path(__file__).resolve())
    report = out / 'REPORT.md'
    report.write_text(text)
    return report


def _verdict_counts(cl):
    n = {v: sum(1 for c in cl if c['verdict'] == v) for v in ('holds', 'does not hold', 'not tested')}
    return f"{n['holds']} hold, {n['does not hold']} do not hold, {n['not tested']} not tested"


def report_markdown(metrics, claims, figures, index, notes, quick=False, root: Path | None = None) -> str:
    now = _dt.datetime.now().strftime('%Y-%m-%d %H:%M')
    rev = _git_rev(root.parent if root else Path.cwd())
    L = ['# Reproducing Meradi et al. (2022) from bags', '',
         f'Generated {now} by `scripts/reproduce_paper.sh`{" --quick" if quick else ""} (commit {rev}). '
         'Every number below is computed from the runs\' bags by `quad_psmc.analysis.analyze`; every verdict by '
         '`quad_psmc.analysis.report.evaluate_claims` from those numbers.', '']
    if quick:
        L += [f'> **Quick smoke run**: durations and disturbance windows scaled by {QUICK_FACTOR:g} (trajectories '
              'unchanged). The numbers are not comparable with the paper\'s; this run only shows the pipeline works.',
              '']
    L += ['## Contents', '- [Runs](#runs)', '- [Where this implementation disagrees with the paper]'
          '(#where-this-implementation-disagrees-with-the-paper)', '- [Claims](#claims)',
          '- [Table 3](#table-3)', '- [All scenarios](#all-scenarios)', '- [Figures](#figures)', '']
    # runs
    L += ['## Runs', '', '| run | scenario | controller | gains | status | simulated s | wall s |',
          '|---|---|---|---|---|---|---|']
    by_run = {m.get('run'): m for m in metrics}
    for r in index:
        m = by_run.get(Path(r['run_dir']).name, {})
        sim = m.get('t1_s')
        status = r['status'] if r['status'] != 'ok' else (m.get('run_status') or 'ok')
        if r.get('message') and r['status'] != 'ok':
            status += f": {r['message']}"
        L.append(f"| {Path(r['run_dir']).name} | {r['scenario']} | {r['controller']} | {r['gain_set']} | {status} | "
                 f"{_f(sim)} | {r.get('wall_s') or '—'} |")
    if notes:
        L += [''] + [f'- {n}' for n in notes]
    L.append('')
    # disagreements
    L += ['## Where this implementation disagrees with the paper', '']
    for g, cl in claims.items():
        bad = [c for c in cl if c['verdict'] == 'does not hold']
        untested = [c for c in cl if c['verdict'] == 'not tested']
        L.append(f'**Gain set `{g}`** ({_verdict_counts(cl)}):')
        L.append('')
        if bad:
            L += [f"- *{c['claim']}* ({c['paper']}) **does not hold** here: {c['evidence']}" for c in bad]
        else:
            L.append('- every claim tested holds.')
        if untested:
            L.append(f"- not tested: {', '.join(c['claim'] for c in untested)} (see the claims table).")
        diverged = [m for m in metrics if m.get('gain_set') == g and _usable(m) and _diverged(m)]
        if diverged:
            L.append('- diverged or faulted runs: '
                     + ', '.join(f"{m.get('scenario')}/{controller_of(m)}" for m in diverged)
                     + f' (max position error above {DIVERGED_M:g} m, or the run ended with a fault).')
        t3 = table3_disagreements(metrics, g)
        if t3:
            L.append('- Table 3 cells off by more than 3x: ' + '; '.join(t3) + '.')
        L.append('')
    L += ['Beyond the claims, by construction: the paper gives no trajectory sizes, speeds, durations or wind '
          'coupling; ours are documented in README.md (Scenarios, Wind and uncertainty). The paper\'s Table 3 '
          'compares SMC and IBC of its ref. [28], which are not implemented here; our DSMC stands beside its SMC '
          'only as the closest counterpart, and its IBC rows are listed for reference.', '']
    # claims
    L += ['## Claims', '', 'Each claim of the paper\'s Section 3, the criterion that decides it, and this run\'s '
          'numbers. *not tested*: a run it needs is missing (controller not available in this build) or failed.', '']
    for g, cl in claims.items():
        L += [f'### Gain set `{g}`', '', claims_markdown(cl), '']
    # table 3
    L += ['## Table 3', '', 'Straight line (`table3_line`, `table3_line_wind`): CSE and CEE per input (eq. 29), mean '
          'compute time per step, PRMSE (eq. 30) and ARMSE (eq. 31); the paper\'s values beside ours where a '
          'counterpart exists (our DSMC beside its SMC, our NMPC beside its NMPC; PSMC is not in Table 3).', '']
    for g in claims:
        L += [table3_markdown(metrics, g), '']
    # summary
    L += ['## All scenarios', '', '"max err in window": the largest position error inside each disturbance window '
          '(wind gusts; mass/inertia variation; input disturbance du). "settle s": the time from which the position '
          'error stays below 0.1 m.', '']
    for g in claims:
        L += [f'### Gain set `{g}`', '', summary_markdown(metrics, g), '']
    # figures
    L += ['## Figures', '', 'Per scenario and gain set, all controllers overlaid (DSMC with saturation dash-dotted as '
          "in the paper's Fig. 5), disturbance windows shaded, eq. 28 bounds dashed on the inputs.", '']
    for (scen, g), files in figures.items():
        L += [f'### {scen} — gains `{g}`', '']
        L += [f'![{Path(f).stem}]({f})' for f in files]
        L.append('')
    return '\n'.join(L) + '\n'


# --- progress of a running scenario ---------------------------------------------------------------------
def _alive(pid: int) -> bool:
    """Is process ``pid`` running (a zombie waiting to be reaped is not)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
        return stat[stat.rindex(')') + 2] != 'Z'
    except (OSError, ValueError, IndexError):
        return True


def watch(bag_dir: Path, total_s: float, pid: int, label: str = '', interval: float = 1.0, stream=None) -> int:
    """Print the simulated time a run has recorded (from its growing MCAP) until process ``pid``
    exits. On a terminal one updating line; otherwise a line every 15 s."""
    from quad_psmc.io.bag_reader import McapProgress
    stream = stream or sys.stdout
    tty = stream.isatty()
    prog = None
    t_start = time.monotonic()
    last_print = 0.0
    shown = False
    while _alive(pid):
        if prog is None:
            files = sorted(Path(bag_dir).glob('*.mcap')) if Path(bag_dir).is_dir() else []
            if files:
                prog = McapProgress(files[0])
        ns = prog.poll() if prog else None
        now = time.monotonic()
        sim = (ns or 0) / 1e9
        text = f'  {label}: {sim:5.1f} / {total_s:g} s simulated, {now - t_start:4.0f} s wall'
        if tty:
            stream.write('\r' + text + '   ')
            stream.flush()
            shown = True
        elif now - last_print >= 15:
            if ns is not None:
                stream.write(text + '\n')
                stream.flush()
            last_print = now
        time.sleep(interval)
    if tty and shown:
        stream.write('\r' + ' ' * 100 + '\r')
        stream.flush()
    return 0

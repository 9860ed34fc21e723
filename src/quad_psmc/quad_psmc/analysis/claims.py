"""The paper's qualitative claims as a registry of small checks (``CLAIMS``, in the paper's
order): each takes a ``ClaimContext`` (the gain set, the input span, the runs' metrics dicts and
two helpers) and records one verdict with the numbers that decide it; its criterion is stated
next to it. Pure: metrics dicts in, verdict dicts out; ``report.build`` reads the bags."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple
from collections.abc import Callable

import numpy as np

from quad_psmc.analysis.metrics import INPUTS
from quad_psmc.analysis.bootstrap import bootstrap_ci
from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.core.model import QuadParams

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
    return fmt_sig(v, digits, strip=True, none='n/a', unit=unit)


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



class ClaimContext(NamedTuple):
    g: str                      # the gain set the runs were flown with
    span: list                  # eq. 28 range of each input (for the bound tolerance)
    runs: list                  # metrics dicts
    usable: Callable            # usable(scenario, controller) -> metrics dict or None
    done: Callable              # done(claim, verdict, evidence, missing=()) records the verdict
    F: Callable                 # F(scenario, *figure kinds) -> figure paths


#: the claim checks, in the paper's order
CLAIMS: list[Callable[[ClaimContext], None]] = []


def register(check):
    CLAIMS.append(check)
    return check


@register
def claim_dsmc_torque_limits_case1(ctx: ClaimContext) -> None:
    """1. DSMC exceeds the pitch and yaw torque limits in case 1"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_all_track_case1(ctx: ClaimContext) -> None:
    """2. all controllers track the figure-8 (case 1)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_nmpc_wind_deviation_case2(ctx: ClaimContext) -> None:
    """3. NMPC deviates up to 0.4 m under wind (case 2)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_dsmc_psmc_track_wind_case2(ctx: ClaimContext) -> None:
    """4. DSMC and PSMC track under wind (case 2)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_psmc_within_bounds(ctx: ClaimContext) -> None:
    """5. PSMC keeps its inputs within bounds (all cases). Decided on the optimiser's own first
    input before clipping (``bound_violations_raw``, from the controller status) where the run has
    it: the recorded command is clipped to eq. 28 after the solve, so it is within bounds by
    construction and could not decide the claim."""
    g, span, runs, usable, done, F = ctx
    c = _claim('psmc_within_bounds', 'PSMC keeps its inputs within bounds (all cases)',
               'Sec. 3.2-3.3, Figs. 3(e)-(h), 5(e)-(h), 6(e)-(h)',
               [figure_name(s, g, 'inputs') for s in SCENARIOS[:3]],
               f'in every scenario run, the optimiser\'s first input before clipping never beyond eq. 28 by more '
               f'than {BOUND_TOL:.1%} of the range')
    present = [(s, usable(s, 'psmc')) for s in SCENARIOS]
    present = [(s, m) for s, m in present if m is not None]
    miss = [f'{s}: {x}' for s in SCENARIOS for x in _missing(runs, s, ['psmc'], g)]
    if not present:
        done(c, 'not tested', '', miss)
        return
    bad, raw = [], all(m.get('bound_violations_raw') for _, m in present)
    for s, m in present:
        ex = _exceeds(m, key='bound_violations_raw' if raw else 'bound_violations_cmd', span=span)
        bad += [f'{s} {INPUTS[j]} {ex[j][1]} steps (worst {_f(ex[j][0])})' for j in range(4) if ex[j]]
    where = f'all {len(present)} scenarios run' if len(present) > 1 else present[0][0]
    text = (f'optimiser\'s raw input within bounds in {where}' if not bad else 'exceeded: ' + '; '.join(bad)) + '.'
    text += (' The recorded command is clipped to eq. 28, so it is within bounds by construction; the raw input '
             'can leave them only by solver tolerance (the OCP holds eq. 28 as hard bounds).' if raw else
             ' By construction: these runs carry only the clipped command, which cannot leave eq. 28.')
    done(c, 'holds' if not bad else 'does not hold', text, miss)


@register
def claim_dsmc_sat_deviates_wind_case2(ctx: ClaimContext) -> None:
    """6. DSMC with saturation deviates under wind (case 2)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_dsmc_limits_mismatch_case3(ctx: ClaimContext) -> None:
    """7. DSMC exceeds input limits under mismatch (case 3)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_nmpc_lowest_cee(ctx: ClaimContext) -> None:
    """8. NMPC has the lowest control effort (CEE)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_psmc_best_mismatch_case3(ctx: ClaimContext) -> None:
    """9. PSMC tracks best under mismatch (case 3)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_table3_nominal_small_errors(ctx: ClaimContext) -> None:
    """10. Table 3 nominal: small errors for every controller"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_table3_wind_smc_better(ctx: ClaimContext) -> None:
    """11. Table 3 with disturbances: SMC (here DSMC) tracks better than NMPC"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_nmpc_slowest(ctx: ClaimContext) -> None:
    """12. NMPC has the highest computational burden"""
    g, span, runs, usable, done, F = ctx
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
        done(c, 'not tested', '', [f'{s}: {x}' for s in ('table3_line', 'table3_line_wind')
                                   for x in _missing(runs, s, ('dsmc', 'nmpc'), g)])
    else:
        done(c, 'holds' if ok else 'does not hold', '; '.join(rows) + '.')


@register
def claim_faster_response_case1(ctx: ClaimContext) -> None:
    """13. DSMC and PSMC respond faster than NMPC (case 1)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_psmc_less_chattering_case2(ctx: ClaimContext) -> None:
    """14. PSMC has less chattering than DSMC under wind (case 2)"""
    g, span, runs, usable, done, F = ctx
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


@register
def claim_dsmc_limits_wind_case2(ctx: ClaimContext) -> None:
    """15. DSMC exceeds the control limits under wind (case 2)"""
    g, span, runs, usable, done, F = ctx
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


def evaluate_claims(runs: list[dict], gain_set: str, span=None) -> list[dict]:
    """Every claim of the paper (the ``CLAIMS`` registry, in order) checked on ``runs`` (metrics
    dicts) of one gain set.

    Verdicts: 'holds', 'does not hold', or 'not tested' (a run it needs is missing or failed).
    A claim about several controllers is decided on those that ran; ``evidence`` names the
    others."""
    span = span or u_span()
    claims = []

    def done(c, verdict, evidence, missing=()):
        c['verdict'] = verdict
        c['evidence'] = (evidence + (f" Not included: {'; '.join(missing)}." if missing else '')).strip()
        c['numbers'], c['not_included'] = evidence.strip(), list(missing)   # the two parts, for claim_sentences
        claims.append(c)

    def usable(scen, ctrl):
        m = _pick(runs, scen, ctrl, gain_set)
        return m if _usable(m) else None

    def figures(scen, *kinds):
        return [figure_name(scen, gain_set, k) for k in kinds]

    ctx = ClaimContext(gain_set, span, runs, usable, done, figures)
    for check in CLAIMS:
        check(ctx)
    return claims


# =====================================================================================================
# Verdicts over seeds (issue 13). Each claim is a statistic of one seed's runs (``SeedRuns``), with
# its criterion beside it; ``decide`` takes the median over the evaluation seeds with a 95 %
# percentile-bootstrap interval (analysis.bootstrap.bootstrap_ci) and calls the claim *holds* when
# the whole interval meets the criterion, *does not hold* when none of it does, *inconclusive*
# when the interval straddles it. A diverged run's statistic is +-DIVERGED_VALUE (finite, so the
# bootstrap keeps it). Caveats are decided by code, from the same runs.
# =====================================================================================================

DIVERGED_VALUE = 1e12
#: scenarios whose run has no random element (no gusts, no random mass phase): one run stands for
#: every seed (a campaign may run them with one seed only)
SEED_INDEPENDENT = ('case1_figure8', 'table3_line')
#: the paper's Table 3 CSE of the thrust, without and with disturbances
PAPER_CSE_T = (45407.0, 60241.0)


@dataclass(frozen=True)
class Criterion:
    op: str                  # '<', '>' or 'in'
    value: object            # threshold, or (lo, hi) for 'in'
    unit: str = ''

    def text(self) -> str:
        if self.op == 'in':
            return f'in [{self.value[0]:g}, {self.value[1]:g}] {self.unit}'.rstrip()
        return f'{self.op} {self.value:g} {self.unit}'.rstrip()

    def decide(self, lo: float, hi: float) -> str:
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return 'not tested'
        if self.op == '<':
            return 'holds' if hi < self.value else 'does not hold' if lo >= self.value else 'inconclusive'
        if self.op == '>':
            return 'holds' if lo > self.value else 'does not hold' if hi <= self.value else 'inconclusive'
        a, b = self.value
        if lo >= a and hi <= b:
            return 'holds'
        return 'does not hold' if hi < a or lo > b else 'inconclusive'


class SeedRuns(NamedTuple):
    """One seed's runs of one gain set: ``get(scenario, controller)`` -> metrics dict or None."""
    seed: int
    get: Callable


@dataclass
class SeedClaim:
    number: int
    id: str
    claim: str
    statistic: str           # what the per-seed number is
    criterion: Criterion
    fn: Callable             # fn(SeedRuns) -> (value or None, {facts for caveats})
    wind: bool = False       # decided again at every wind force gain
    note: str = ''


SEED_CLAIMS: list[SeedClaim] = []


def seed_claim(number, cid, text, statistic, criterion, wind=False, note=''):
    def wrap(fn):
        SEED_CLAIMS.append(SeedClaim(number, cid, text, statistic, criterion, fn, wind, note))
        return fn
    return wrap


def _div(m) -> bool:
    return m is not None and _diverged(m)


def _excess_frac(ph, key='bound_violations_cmd', span=None) -> list[float]:
    """Worst excess over eq. 28 per input, as a fraction of the input's range (0 inside)."""
    span = span or u_span()
    w = ((ph or {}).get(key) or {}).get('worst_excess') or [0.0] * 4
    return [float(w[j]) / span[j] for j in range(4)]


def _gust_err(m):
    if m is None:
        return None
    if _diverged(m):
        return DIVERGED_VALUE
    return (_phase(m, 'wind') or {}).get('max_position_error_m')


def _settle_or_inf(m):
    if m is None:
        return None
    s = _settle(m)
    return DIVERGED_VALUE if (s is None or _diverged(m)) else s


@seed_claim(1, 'dsmc_torque_limits_case1', 'DSMC exceeds the pitch and yaw torque limits in case 1',
            'min over tau_y, tau_z of DSMC\'s worst command excess over eq. 28 (fraction of the range)',
            Criterion('>', BOUND_TOL))
def s_dsmc_torque_case1(r: SeedRuns):
    m = r.get('case1_figure8', 'dsmc')
    if m is None:
        return None, {}
    ex = _excess_frac(m)
    return min(ex[2], ex[3]), {'diverged': {'dsmc': _div(m)}}


@seed_claim(2, 'all_track_case1', 'All controllers track the figure-8 (case 1)',
            'largest settling time (error < 0.1 m for good) of DSMC, NMPC, PSMC (s)', Criterion('<', SETTLE_BY_S, 's'))
def s_all_track_case1(r: SeedRuns):
    ms = {k: r.get('case1_figure8', k) for k in PAPER_CONTROLLERS}
    if any(m is None for m in ms.values()):
        return None, {}
    return max(_settle_or_inf(m) for m in ms.values()), {'diverged': {k: _div(m) for k, m in ms.items()}}


@seed_claim(3, 'nmpc_wind_deviation_case2', 'NMPC deviates up to 0.4 m under wind (case 2)',
            'NMPC\'s max position error during the gusts (m)', Criterion('in', NMPC_DEVIATION_M, 'm'), wind=True,
            note='calibrated, not tested: the wind force gain (0.2 N s/m) was chosen so that NMPC deviates by '
                 'decimetres; see the sensitivity table')
def s_nmpc_wind(r: SeedRuns):
    m = r.get('case2_square_wind', 'nmpc')
    return _gust_err(m), {'diverged': {'nmpc': _div(m)}}


@seed_claim(4, 'dsmc_psmc_track_wind_case2', 'DSMC and PSMC track under wind (case 2)',
            'larger of DSMC\'s and PSMC\'s max position error during the gusts (m)',
            Criterion('<', WIND_TRACK_TOL_M, 'm'), wind=True)
def s_track_wind(r: SeedRuns):
    ms = {k: r.get('case2_square_wind', k) for k in ('dsmc', 'psmc')}
    if any(m is None for m in ms.values()):
        return None, {}
    return max(_gust_err(m) for m in ms.values()), {'diverged': {k: _div(m) for k, m in ms.items()}}


@seed_claim(5, 'psmc_within_bounds', 'PSMC keeps its inputs within bounds (all cases)',
            'PSMC\'s worst excess over eq. 28 of the optimiser\'s own first input before clipping, over the '
            'scenarios (fraction of the range)', Criterion('<', BOUND_TOL))
def s_psmc_bounds(r: SeedRuns):
    ms = [r.get(s, 'psmc') for s in SCENARIOS]
    ms = [m for m in ms if m is not None]
    if not ms:
        return None, {}
    raw = [m for m in ms if 'bound_violations_raw' in m]
    cmd = max(max(_excess_frac(m)) for m in ms)
    if not raw:
        return None, {'cmd_excess': cmd, 'no_raw': True}
    return max(max(_excess_frac(m, 'bound_violations_raw')) for m in raw), {'cmd_excess': cmd}


@seed_claim(6, 'dsmc_sat_deviates_wind_case2', 'DSMC with saturation deviates under wind (case 2)',
            'saturated DSMC\'s max position error over the unsaturated DSMC\'s', Criterion('>', SAT_FACTOR), wind=True)
def s_sat_deviates(r: SeedRuns):
    ms, mu = r.get('case2_square_wind', 'dsmc-sat'), r.get('case2_square_wind', 'dsmc')
    if ms is None or mu is None:
        return None, {}
    es = DIVERGED_VALUE if _div(ms) else ms.get('max_position_error_m')
    eu = DIVERGED_VALUE if _div(mu) else mu.get('max_position_error_m')
    engaged = (mu.get('bound_violations_cmd') or {}).get('any_steps', 0) > 0
    if es is None or not eu:
        return None, {}
    return es / eu, {'diverged': {'dsmc': _div(mu), 'dsmc-sat': _div(ms)}, 'saturation_engaged': engaged}


@seed_claim(7, 'dsmc_limits_mismatch_case3', 'DSMC exceeds the input limits under model mismatch (case 3)',
            'DSMC\'s worst command excess over eq. 28 during the mass/inertia variation, any input (fraction of '
            'the range)', Criterion('>', BOUND_TOL))
def s_dsmc_limits_case3(r: SeedRuns):
    m = r.get('case3_helix_mismatch', 'dsmc')
    ph = _phase(m, 'mass_variation') if m else None
    if ph is None or not ph.get('steps', 1):
        return None, {'ended_before_window': m is not None}
    return max(_excess_frac(ph)), {'diverged': {'dsmc': _div(m)}}


@seed_claim(8, 'nmpc_lowest_cee', 'NMPC has the lowest control effort (CEE)',
            'share of (scenario, input) pairs where NMPC\'s CEE is at or below DSMC\'s and PSMC\'s',
            Criterion('>', 0.999))
def s_nmpc_cee(r: SeedRuns):
    pairs, won, div = 0, 0, {}
    for s in SCENARIOS:
        nm = r.get(s, 'nmpc')
        others = [(k, r.get(s, k)) for k in ('dsmc', 'psmc')]
        others = [(k, o) for k, o in others if o is not None and o.get('cee')]
        if nm is None or not nm.get('cee') or not others:
            continue
        div.update({f'{s}:{k}': _div(o) for k, o in others})
        for j in range(4):
            pairs += 1
            won += nm['cee'][j] <= min(o['cee'][j] for _, o in others)
    return (won / pairs if pairs else None), {'diverged': div}


@seed_claim(9, 'psmc_best_mismatch_case3', 'PSMC tracks best under model mismatch (case 3)',
            'PSMC\'s PRMSE over the lowest of DSMC\'s and NMPC\'s', Criterion('<', 1.0))
def s_psmc_best_case3(r: SeedRuns):
    ps = r.get('case3_helix_mismatch', 'psmc')
    others = {k: r.get('case3_helix_mismatch', k) for k in ('dsmc', 'nmpc')}
    others = {k: o for k, o in others.items() if o is not None}
    if ps is None or not others:
        return None, {}
    facts = {'diverged': {'psmc': _div(ps), **{k: _div(o) for k, o in others.items()}}}
    if _div(ps):
        return DIVERGED_VALUE, facts
    best = min(DIVERGED_VALUE if _div(o) else o.get('prmse_cm', math.inf) for o in others.values())
    return ps.get('prmse_cm', math.inf) / best, facts


@seed_claim(10, 'table3_nominal_small_errors', f'Without disturbances every controller tracks the line with PRMSE '
            f'< {TABLE3_PRMSE_CM:g} cm and ARMSE < {TABLE3_ARMSE_DEG:g} deg',
            f'largest of PRMSE / {TABLE3_PRMSE_CM:g} cm and ARMSE (common flatness reference) / '
            f'{TABLE3_ARMSE_DEG:g} deg over DSMC, NMPC, PSMC', Criterion('<', 1.0))
def s_table3_nominal(r: SeedRuns):
    ms = {k: r.get('table3_line', k) for k in PAPER_CONTROLLERS}
    ms = {k: m for k, m in ms.items() if m is not None}
    if not ms:
        return None, {}
    worst = max(max(m.get('prmse_cm', math.inf) / TABLE3_PRMSE_CM,
                    m.get('armse_common_deg', m.get('armse_deg', math.inf)) / TABLE3_ARMSE_DEG) for m in ms.values())
    return min(worst, DIVERGED_VALUE), {'diverged': {k: _div(m) for k, m in ms.items()}}


@seed_claim(11, 'table3_wind_smc_better', 'With disturbances the sliding mode controller tracks better than NMPC '
            '(lower PRMSE and ARMSE)', 'larger of SMC/NMPC PRMSE and ARMSE (common reference) ratios on '
            'table3_line_wind (our SMC stands for the paper\'s ref. [28] SMC; DSMC in the caveats)',
            Criterion('<', 1.0), wind=True)
def s_table3_wind(r: SeedRuns):
    n = r.get('table3_line_wind', 'nmpc')
    out, facts = None, {}
    for k in ('smc', 'dsmc'):
        d = r.get('table3_line_wind', k)
        if d is None or n is None:
            continue
        a = lambda m: m.get('armse_common_deg', m.get('armse_deg', math.inf))  # noqa: E731
        ratio = max(d.get('prmse_cm', math.inf) / n.get('prmse_cm', math.inf), a(d) / a(n))
        facts[f'{k}_ratio'] = min(ratio, DIVERGED_VALUE)
        if k == 'smc':
            out = facts['smc_ratio']
    nom, wind = r.get('table3_line', 'nmpc'), n
    if nom and wind and nom.get('cse') and wind.get('cse'):
        facts['rms_thrust_ratio'] = math.sqrt(wind['cse'][0] / nom['cse'][0])
    return out, facts


@seed_claim(12, 'nmpc_slowest', 'NMPC has a higher computational burden than the sliding mode controller',
            'smallest NMPC/DSMC ratio of mean compute time per step over the Table 3 scenarios', Criterion('>', 1.0))
def s_nmpc_slowest(r: SeedRuns):
    ratios = []
    for s in ('table3_line', 'table3_line_wind'):
        d, n = r.get(s, 'dsmc'), r.get(s, 'nmpc')
        if d and n and 'compute_time_ms' in d and 'compute_time_ms' in n:
            ratios.append(n['compute_time_ms']['mean'] / d['compute_time_ms']['mean'])
    return (min(ratios) if ratios else None), {}


@seed_claim(13, 'faster_response_case1', 'DSMC and PSMC respond faster than NMPC (case 1)',
            'larger settling time of DSMC and PSMC minus NMPC\'s (s)', Criterion('<', 0.0, 's'))
def s_faster_case1(r: SeedRuns):
    ms = {k: r.get('case1_figure8', k) for k in ('dsmc', 'psmc', 'nmpc')}
    if any(m is None for m in ms.values()):
        return None, {}
    tn = _settle_or_inf(ms['nmpc'])
    worst = max(_settle_or_inf(ms['dsmc']), _settle_or_inf(ms['psmc']))
    if worst >= DIVERGED_VALUE and tn >= DIVERGED_VALUE:
        return None, {'diverged': {k: _div(m) for k, m in ms.items()}}
    return max(min(worst - tn, DIVERGED_VALUE), -DIVERGED_VALUE), {'diverged': {k: _div(m) for k, m in ms.items()}}


@seed_claim(14, 'psmc_less_chattering_case2', 'PSMC chatters less than DSMC under wind (case 2)',
            'largest PSMC/DSMC ratio of CEE during the gusts over the four inputs', Criterion('<', 1.0), wind=True)
def s_chatter(r: SeedRuns):
    p, d = r.get('case2_square_wind', 'psmc'), r.get('case2_square_wind', 'dsmc')
    if p is None or d is None:
        return None, {}
    facts = {'diverged': {'psmc': _div(p), 'dsmc': _div(d)}}
    if _div(p) or _div(d):        # a diverged run's gust window is cut short: no chatter comparison
        return (DIVERGED_VALUE if _div(p) else 0.0), facts
    pp, dp = _phase(p, 'wind'), _phase(d, 'wind')
    if not (pp and dp and pp.get('cee') and dp.get('cee')):
        return None, {}
    ratio = max(pp['cee'][j] / dp['cee'][j] if dp['cee'][j] > 0 else math.inf for j in range(4))
    return min(ratio, DIVERGED_VALUE), {'diverged': {'psmc': _div(p), 'dsmc': _div(d)}}


@seed_claim(15, 'dsmc_limits_wind_case2', 'DSMC exceeds the roll/pitch torque limits under wind (case 2)',
            'larger of DSMC\'s worst tau_x, tau_y command excess during the gusts (fraction of the range)',
            Criterion('>', BOUND_TOL), wind=True)
def s_dsmc_limits_wind(r: SeedRuns):
    d = r.get('case2_square_wind', 'dsmc')
    ph = _phase(d, 'wind') if d else None
    if ph is None or not ph.get('steps', 1):
        return None, {'ended_before_window': d is not None}
    ex = _excess_frac(ph)
    return max(ex[1], ex[2]), {'diverged': {'dsmc': _div(d)}}


#: per claim, the runs whose divergence makes a "holds" trivial (the rival that lost by diverging)
TRIVIAL_RIVALS = {1: ('dsmc',), 7: ('dsmc',), 15: ('dsmc',), 9: ('dsmc', 'nmpc'), 14: ('dsmc',), 13: ('nmpc',),
                  8: None, 6: ('dsmc-sat',)}


@dataclass
class SeedVerdict:
    number: int
    id: str
    claim: str
    statistic: str
    criterion: str
    verdict: str
    n: int = 0
    median: float = math.nan
    lo: float = math.nan
    hi: float = math.nan
    values: list = field(default_factory=list)
    caveats: list = field(default_factory=list)
    rescued_seeds: list = field(default_factory=list)


def run_controller(m: dict) -> str:
    return controller_of(m)


def index_runs(runs) -> dict:
    """(gain set, seed, scenario, controller) -> metrics dict, for usable runs."""
    out = {}
    for m in runs:
        if _usable(m):
            out[(m.get('gain_set'), int(m.get('seed', 0)), m.get('scenario'), controller_of(m))] = m
    return out


def seed_runs(index: dict, gain_set: str, seed: int, used: list | None = None) -> SeedRuns:
    """The runs of one seed; a SEED_INDEPENDENT scenario falls back to its run at any seed. The
    runs a claim reads are appended to ``used`` (for the rescue flags)."""
    fallback = {}
    for (g, _s, scen, c), m in sorted(index.items(), key=lambda kv: kv[0][1]):
        if g == gain_set and scen in SEED_INDEPENDENT:
            fallback.setdefault((scen, c), m)
    # a controller not flown at this seed (fewer MPC seeds) takes no part in it: its seed-independent
    # run must not make the seed count as one for a claim that also needs its seeded runs
    flown = {c for (g, s, _scen, c) in index if g == gain_set and s == seed}

    def get(scenario, controller):
        if flown and controller not in flown:
            return None
        m = index.get((gain_set, seed, scenario, controller)) or fallback.get((scenario, controller))
        if m is not None and used is not None:
            used.append(m)
        return m
    return SeedRuns(seed, get)


def _caveats(c: SeedClaim, verdict: str, facts: list, n: int) -> list[str]:
    out = [c.note] if c.note else []
    if c.number == 5:
        cmd = max((f.get('cmd_excess', 0.0) for f in facts), default=0.0)
        if any(f.get('no_raw') for f in facts):
            out.append('the runs carry no optimiser input before clipping (u_raw): not tested on it')
        out.append(f'by construction: the OCP holds eq. 28 as hard bounds on its inputs and every fallback is '
                   f'saturated, so only solver tolerance could move the raw input out; the recorded (clipped) '
                   f'command\'s worst excess is {_f(cmd)} of the range')
    if c.number == 6 and facts and not any(f.get('saturation_engaged') for f in facts):
        out.append('vacuous: the unsaturated DSMC\'s command never left eq. 28 in any seed, so saturation never '
                   'engaged and the two runs are the same')
    rivals = TRIVIAL_RIVALS.get(c.number, ())
    if verdict == 'holds' and c.number in TRIVIAL_RIVALS:
        lost = {}
        for f in facts:
            for k, d in (f.get('diverged') or {}).items():
                if d and (rivals is None or k.split(':')[-1] in rivals):
                    lost[k] = lost.get(k, 0) + 1
        if lost:
            out.append('trivial win: ' + ', '.join(f'{k} diverged in {v} of {n} seeds' for k, v in lost.items()))
    if c.number == 11:
        d = [f['dsmc_ratio'] for f in facts if 'dsmc_ratio' in f]
        if d:
            out.append(f'decided on our SMC (the paper\'s SMC is ref. [28]\'s); with DSMC instead the median '
                       f'ratio is {_f(float(np.median(d)))}')
        ours = [f['rms_thrust_ratio'] for f in facts if 'rms_thrust_ratio' in f]
        paper = math.sqrt(PAPER_CSE_T[1] / PAPER_CSE_T[0])
        if ours and float(np.median(ours)) < paper - 0.05:
            out.append(f'the paper\'s disturbed case carried more than wind: its CSE_T {PAPER_CSE_T[1]:g} vs '
                       f'{PAPER_CSE_T[0]:g} is a {_f(paper)}x RMS thrust; ours (wind only) is '
                       f'{_f(float(np.median(ours)))}x (NMPC, median)')
    return out


def _value_text(v: float) -> str:
    if abs(v) >= DIVERGED_VALUE:
        return 'diverged' if v > 0 else '-diverged'
    return _f(v)


def decide(c: SeedClaim, index: dict, gain_set: str, seeds, n_boot: int = 10000, boot_seed: int = 0) -> SeedVerdict:
    vals, facts, rescued = [], [], []
    for s in seeds:
        used = []
        v, f = c.fn(seed_runs(index, gain_set, s, used))
        if v is None:
            continue
        vals.append(float(v))
        facts.append(f)
        if any((m.get('rescues') or 0) > 0 for m in used):
            rescued.append(s)
    sv = SeedVerdict(c.number, c.id, c.claim, c.statistic, c.criterion.text(), 'not tested')
    if not vals:
        sv.caveats = ([c.note] if c.note else []) + [
            'no seed gave a number: the runs it needs are missing, ended (diverged) before the window it '
            'looks at, or all diverged']
        return sv
    x = np.clip(np.asarray(vals), -DIVERGED_VALUE, DIVERGED_VALUE)
    lo, hi = bootstrap_ci(x, np.median, 0.95, n_boot, boot_seed)
    sv.n, sv.median, sv.lo, sv.hi, sv.values = len(x), float(np.median(x)), lo, hi, x.tolist()
    sv.verdict = c.criterion.decide(lo, hi)
    sv.caveats = _caveats(c, sv.verdict, facts, len(x))
    sv.rescued_seeds = rescued
    if rescued:
        sv.caveats.append(f'rescued: seeds {", ".join(map(str, rescued))} used a run in which the MPC was replaced '
                          f'by the saturated DSMC rescue')
    return sv


def decide_all(runs, gain_set: str, seeds, wind_only: bool = False, **kw) -> list[SeedVerdict]:
    """Every seed claim (``SEED_CLAIMS``, in order) over ``seeds`` of ``gain_set``."""
    index = index_runs(runs)
    return [decide(c, index, gain_set, seeds, **kw) for c in sorted(SEED_CLAIMS, key=lambda c: c.number)
            if c.wind or not wind_only]

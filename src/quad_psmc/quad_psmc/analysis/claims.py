"""The paper's claims, each written once: the sentence it quotes, the controllers it compares,
a statistic over one evaluation instance's runs, and a criterion (``CATALOGUE``, in the paper's
order). Pure: metrics dicts in (as ``analyze`` and the campaign engine write them), readings out;
:mod:`quad_psmc.analysis.verdicts` turns readings into verdicts.

A reading's statistic is written so that the claim is a one-sided or an interval criterion on
it. Comparisons are ratios (the claimed controller over its best rival, the worst case over the
scenarios and inputs the claim names), so they carry an equivalence margin. A diverged run
counts as the worst value (``DIVERGED_VALUE``) for the controller the claim is about; a rival
that diverged or a run flown by the rescue law makes the reading rest on it (vacuous).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from quad_psmc.analysis.metrics import DIVERGENCE_LIMIT_M, INPUTS
from quad_psmc.analysis.verdicts import DIVERGED_VALUE, Criterion, Decision, Reading, decide
from quad_psmc.core.disturbances import DEFAULT_FORCE_GAIN
from quad_psmc.core.model import QuadParams

#: the paper's scenarios, in its order
SCENARIOS = ('case1_figure8', 'case2_square_wind', 'case3_helix_mismatch', 'table3_line', 'table3_line_wind')
#: every controller the study flies ('dsmc-sat': DSMC with its input saturation on)
CONTROLLERS = ('dsmc', 'dsmc-sat', 'smc', 'ibc', 'nmpc', 'psmc')
#: scenarios with no random element: one run stands for every seed
SEED_INDEPENDENT = ('case1_figure8', 'table3_line')
TABLE3 = ('table3_line', 'table3_line_wind')
CASE1, CASE2, CASE3 = SCENARIOS[:3]
BOUND_TOL = 1e-3          # an input beyond eq. 28 by more than 0.1 % of its range
MARGIN = 0.05             # equivalence margin of the comparisons (ratios within +/-5 %)
TORQUES = (1, 2, 3)       # CSE of the thrust is m g squared per step for every law: shown beside
#: our controller -> the paper's Table 3 row it stands beside
PAPER_COUNTERPART = {'smc': 'SMC', 'ibc': 'IBC', 'nmpc': 'NMPC', 'dsmc': 'SMC'}


def controller_of(m: dict) -> str:
    mode = m.get('mode') or '?'
    return f'{mode}-sat' if mode == 'dsmc' and m.get('saturate') else str(mode)


def u_span() -> list[float]:
    p = QuadParams()
    return [float(b - a) for a, b in zip(p.u_min, p.u_max)]


SPAN = u_span()


# --- what one run says -------------------------------------------------------------------------------
def diverged(m: dict) -> bool:
    e = m.get('max_position_error_m')
    status = (m.get('campaign') or {}).get('status') or m.get('campaign_status')
    return (m.get('run_status', 'finished') != 'finished' or status == 'diverged' or e is None
            or not math.isfinite(e) or e > DIVERGENCE_LIMIT_M)


def rescued(m: dict) -> bool:
    return (m.get('rescues') or 0) > 0


def phase(m: dict | None, name: str | None) -> dict | None:
    """The metrics of a disturbance window (``None``: the whole run)."""
    if m is None or name is None:
        return m
    ph = (m.get('phases') or {}).get(name)
    return ph if ph and ph.get('steps', 1) else None


def excess(m: dict, inputs=range(4), key: str = 'bound_violations_cmd') -> float:
    """Largest worst excess over eq. 28 of ``inputs``, as a fraction of each input's range."""
    w = (m.get(key) or {}).get('worst_excess') or [0.0] * 4
    return max(float(w[j]) / SPAN[j] for j in inputs)


def run_id(m: dict) -> tuple:
    """The identity of the run behind a metrics dict (a seed twin is its representative's run)."""
    # a realism profile's sensor noise makes every seed a run of its own (docs/realism.md)
    alike = m.get('scenario') in SEED_INDEPENDENT and not m.get('realism_seeded')
    seed = None if alike else m.get('same_as_seed', m.get('seed'))
    return (m.get('scenario'), controller_of(m), m.get('gain_set'), seed, m.get('force_gain'))


class Runs:
    """The runs of one evaluation instance: ``get(scenario, controller)`` -> metrics or None."""

    def __init__(self, get: Callable[[str, str], dict | None]):
        self._get = get
        self.used: list[dict] = []

    def get(self, scenario: str, controller: str) -> dict | None:
        m = self._get(scenario, controller)
        if m is not None and 'steps' in m and 'error' not in m:
            self.used.append(m)
            return m
        return None

    def reading(self, value, vacuous=None, not_tested=None, binding=None, **beside) -> Reading:
        """A reading resting on the runs used so far, or only on those of the scenarios in
        ``binding`` (the ones whose numbers decide the statistic: they count the independent runs)."""
        used = [m for m in self.used if binding is None or m['scenario'] in binding]
        why = vacuous or next((f'{controller_of(m)} in {m["scenario"]} was rescued' for m in used if rescued(m)), None)
        return Reading(value, tuple(sorted(set(map(run_id, used)), key=str)), beside, why, not_tested)


# --- reading patterns --------------------------------------------------------------------------------
def compare(r: Runs, claimed: str, rivals, scenarios, metric, window=None, lower=True,
            worst_if_diverged=True) -> Reading:
    """``claimed``'s metric over its best rival's, the worst case over scenarios and elements.

    ``metric(m)`` gives a list (one value per input) or a number; ``lower``: the claimed
    controller should have the lower value (statistic = max ratio, < 1), else the higher
    (statistic = min ratio, > 1). A claimed controller that diverged gives the worst value; a
    rival that diverged makes the reading rest on it (so does the claimed one, when
    ``worst_if_diverged`` is False: its metric is still compared). A missing run of the claimed
    controller or of any rival, or a missing metric: no value. The reading rests on the runs of
    the scenario that gives the worst case."""
    worst, worst_s, lost, beside = None, None, [], {}
    pick = max if lower else min
    for s in scenarios:
        mc, mr = r.get(s, claimed), {k: r.get(s, k) for k in rivals}
        if mc is None or None in mr.values():
            return Reading()
        lost += [f'{k} diverged in {s}' for k, v in mr.items() if diverged(v)]
        if diverged(mc) and worst_if_diverged:
            worst, worst_s = (DIVERGED_VALUE if lower else 0.0), s
            continue
        if diverged(mc):
            lost.append(f'{claimed} diverged in {s}')
        pc, ok = phase(mc, window), {k: phase(v, window) for k, v in mr.items() if not diverged(v)}
        if pc is None or None in ok.values():
            return Reading()
        vc, vr = _as_list(metric(pc)), {k: _as_list(metric(v)) for k, v in ok.items()}
        for j, a in enumerate(vc):
            best = [v[j] for v in vr.values()]
            ratio = _ratio(a, (min if lower else max)(best)) if best else (0.0 if lower else DIVERGED_VALUE)
            if math.isnan(ratio):
                return Reading()
            if worst is None or pick(worst, ratio) != worst:
                worst, worst_s = ratio, s
        beside.update({f'{claimed}/{k} {s}': pick(_ratio(a, b) for a, b in zip(vc, v)) for k, v in vr.items()})
    return r.reading(worst, vacuous=lost[0] if lost else None, binding=(worst_s,), **beside)


def _as_list(v) -> list[float]:
    return [float(x) for x in v] if isinstance(v, (list, tuple)) else [float(v)]


def _ratio(a: float, b: float) -> float:
    """a / b, capped at DIVERGED_VALUE; an infinite rival gives 0, a missing number NaN."""
    if math.isnan(a) or math.isnan(b) or b < 0:
        return math.nan
    if b == 0:
        return 1.0 if a == 0 else DIVERGED_VALUE
    if math.isinf(b):
        return 0.0 if math.isfinite(a) else math.nan
    return min(a / b, DIVERGED_VALUE)


def limit_excess(r: Runs, scenario: str, inputs, windows=(None,), agg=max) -> Reading:
    """DSMC's command excess over eq. 28 on ``inputs`` (``agg`` over them), the largest over the
    disturbance ``windows`` (None: the whole run) it lived to see; each window's beside."""
    m = r.get(scenario, 'dsmc')
    if m is None:
        return Reading()
    per = {w: agg(excess(ph, [j]) for j in inputs) for w in windows if (ph := phase(m, w)) is not None}
    if not per:
        return r.reading(0.0, not_tested=f"DSMC ended before the {' and '.join(map(str, windows))} window")
    beside = {f'in {w}': v for w, v in per.items()} if len(windows) > 1 else {}
    return r.reading(max(per.values()), vacuous='DSMC diverged (a diverging loop exceeds every limit)'
                     if diverged(m) else None, **beside)


def cee(inputs=range(4)):
    return lambda m: [(m.get('cee') or [math.nan] * 4)[j] for j in inputs]


def cse(inputs=range(4)):
    return lambda m: [(m.get('cse') or [math.nan] * 4)[j] for j in inputs]


def tracking(m):
    """PRMSE and the ARMSE against the common (flatness) attitude reference."""
    return [m.get('prmse_cm', math.inf), m.get('armse_common_deg', m.get('armse_deg', math.inf))]


def gust_error(m):
    return m.get('max_position_error_m', math.inf)


def compute_ms(m):
    return (m.get('compute_time_ms') or {}).get('mean', math.nan)


def settle(m: dict) -> float:
    s = m.get('settle_time_s')
    return DIVERGED_VALUE if diverged(m) or s is None else float(s)


# --- the catalogue -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One claim of the paper: what it says, where, about whom, and how it is decided."""

    number: int
    id: str
    text: str                 # the claim in a few words
    paper: str                # the paper's sentence, quoted
    section: str              # where the paper makes it
    controllers: tuple        # the controllers it compares (or is about)
    statistic: str            # what the number is
    criterion: Criterion
    read: Callable[[Runs], Reading]
    beside: tuple = ()        # controllers shown beside, not compared
    wind: bool = False        # decided again at every wind force gain
    note: str = ''            # a caveat that is always true
    figures: tuple = ()       # (scenario, figure kind) pairs that show it
    basis: str = ''           # 'by construction' or 'calibrated': why the verdict cannot come out otherwise

    def decide(self, readings, **kw) -> Decision:
        d = decide(readings, self.criterion, **kw)
        if self.note:
            d.caveats.insert(0, self.note)
        return d


def _settle_case1(r: Runs) -> Reading:
    ms = {k: r.get(CASE1, k) for k in ('dsmc', 'nmpc', 'psmc')}
    if None in ms.values():
        return Reading()
    return r.reading(max(settle(m) for m in ms.values()), **{f'{k} settle s': settle(m) for k, m in ms.items()})


def _faster_case1(r: Runs) -> Reading:
    ms = {k: r.get(CASE1, k) for k in ('dsmc', 'psmc', 'nmpc')}
    if None in ms.values():
        return Reading()
    worst, tn = max(settle(ms['dsmc']), settle(ms['psmc'])), settle(ms['nmpc'])
    return r.reading(worst - tn if worst < DIVERGED_VALUE else DIVERGED_VALUE,
                     vacuous='NMPC diverged' if diverged(ms['nmpc']) else None,
                     **{f'{k} settle s': settle(m) for k, m in ms.items()})


def _nmpc_gust(r: Runs) -> Reading:
    m = r.get(CASE2, 'nmpc')
    if m is None:
        return Reading()
    ph = phase(m, 'wind')
    return r.reading(DIVERGED_VALUE if diverged(m) or ph is None else gust_error(ph))


def _psmc_bounds(r: Runs, mode='psmc', scenarios=SCENARIOS) -> Reading:
    ms = [m for m in (r.get(s, mode) for s in scenarios) if m is not None]
    if not ms:
        return Reading()
    raw = [m for m in ms if m.get('bound_violations_raw')]
    cmd = max(excess(m) for m in ms)
    if not raw:
        return r.reading(cmd, not_tested=f'the runs carry no {mode.upper()} input before clipping (u_raw)')
    bad = next((f'{mode.upper()} diverged in {m["scenario"]}' for m in ms if diverged(m)), None)
    return r.reading(max(excess(m, key='bound_violations_raw') for m in raw), vacuous=bad, **{'clipped command': cmd})


def _sat_deviates(r: Runs) -> Reading:
    ms, mu = r.get(CASE2, 'dsmc-sat'), r.get(CASE2, 'dsmc')
    if ms is None or mu is None:
        return Reading()
    engaged = (mu.get('bound_violations_cmd') or {}).get('any_steps', 0) > 0
    es = DIVERGED_VALUE if diverged(ms) else gust_error(ms)
    why = ('the unsaturated DSMC diverged: the claim contrasts a saturated DSMC with one that tracks'
           if diverged(mu) else None if engaged else
           "the unsaturated DSMC's command never left eq. 28, so saturation never engaged (the two runs are the same)")
    return r.reading(_ratio(es, gust_error(mu)), not_tested=why,
                     **{'saturated max error m': es, 'unsaturated max error m': gust_error(mu)})


def _table3_small(r: Runs) -> Reading:
    ms = {k: r.get('table3_line', k) for k in ('ibc', 'smc', 'nmpc')}
    if None in ms.values():
        return Reading()
    worst = max(DIVERGED_VALUE if diverged(m) else max(m.get('prmse_cm', math.inf) / 0.06,
                                                      tracking(m)[1] / 0.09) for m in ms.values())
    beside = {f'{k} PRMSE cm': m.get('prmse_cm') for k, m in ms.items()}
    return r.reading(min(worst, DIVERGED_VALUE), **beside)


def _ratio_claim(claimed, rivals, scenarios, metric, window=None, lower=True, worst_if_diverged=True):
    return lambda r: compare(r, claimed, rivals, scenarios, metric, window, lower, worst_if_diverged)


def _track_wind(r: Runs) -> Reading:
    """Claim 4: both DSMC and PSMC against NMPC (the larger of their two ratios)."""
    a = compare(r, 'dsmc', ('nmpc',), (CASE2,), gust_error, 'wind')
    b = compare(r, 'psmc', ('nmpc',), (CASE2,), gust_error, 'wind')
    if a.value is None or b.value is None:
        return Reading()
    m = {k: phase(r.get(CASE2, k), 'wind') for k in ('dsmc', 'psmc', 'nmpc')}
    absolute = {f'{k} max error m': gust_error(v) if v else DIVERGED_VALUE for k, v in m.items()}
    return r.reading(max(a.value, b.value), vacuous=a.vacuous or b.vacuous,
                     **{'smaller of the two ratios': min(a.value, b.value), **absolute})


def _chatter(r: Runs, scenario: str, window: str) -> Reading:
    """Claim 14: PSMC over DSMC CEE on roll and pitch; thrust, yaw and the power share above the
    chattering frequency beside."""
    out = compare(r, 'psmc', ('dsmc',), (scenario,), cee((1, 2)), window)
    side = compare(r, 'psmc', ('dsmc',), (scenario,), cee((0, 3)), window)
    if out.value is None:
        return out
    out.beside = {'thrust and yaw ratio': side.value}
    for k in ('psmc', 'dsmc'):
        ph = phase(r.get(scenario, k), window) or {}
        share = ph.get('chatter_share')
        if share:
            out.beside[f'{k} power share above the chattering frequency, tau_x'] = share[1]
    return out


_LT1, _GT1 = Criterion('<', 1.0, margin=MARGIN), Criterion('>', 1.0, margin=MARGIN)
_EXCEEDS, _WITHIN = Criterion('>', BOUND_TOL), Criterion('<', BOUND_TOL)
_BY_CONSTRUCTION = ('by construction: the OCP holds eq. 28 as hard bounds on its inputs and every fallback is '
                    'saturated, so only solver tolerance could move its input before clipping out of them')

CATALOGUE: tuple[Claim, ...] = (
    Claim(1, 'dsmc_torque_limits_case1', 'DSMC exceeds the pitch and yaw torque limits in case 1',
          'the DSMC has a large control effort exceeding the control limits for the pitch and yaw torques in '
          'comparison with PSMC and NMPC', 'Sec. 3.1, Fig. 3(g)-(h)', ('dsmc',),
          "smaller of DSMC's worst tau_y and tau_z command excess over eq. 28 (fraction of the range)", _EXCEEDS,
          lambda r: limit_excess(r, CASE1, (2, 3), agg=min), beside=('psmc', 'nmpc'), figures=((CASE1, 'inputs'),)),
    Claim(2, 'all_track_case1', 'All controllers track the figure-8 (case 1)',
          'all controllers achieve successful tracking', 'Sec. 3.1, Fig. 3(a)-(d), (i)', ('dsmc', 'nmpc', 'psmc'),
          'largest settling time (error below 0.1 m to the end) of DSMC, NMPC, PSMC (s)', Criterion('<', 10.0, 's'),
          _settle_case1, figures=((CASE1, 'tracking'), (CASE1, 'path3d'))),
    Claim(3, 'nmpc_wind_deviation_case2', 'NMPC deviates up to 0.4 m under wind (case 2)',
          'The NMPC fails to track the reference trajectory in the presence of wind, in particular in X and Y '
          'positions Figures 5(a) and 5(b) which has a large error that reaches 0.4 m', 'Sec. 3.2, Fig. 5(a)-(b)',
          ('nmpc',), "NMPC's max position error during the gusts (m)", Criterion('in', (0.2, 0.8), 'm'), _nmpc_gust,
          wind=True, basis='calibrated',
          note=f'calibrated, not tested: the wind force gain ({DEFAULT_FORCE_GAIN[0]:g} N s/m) was chosen so that '
               'NMPC deviates by decimetres; see the sensitivity to the wind coupling',
          figures=((CASE2, 'tracking'), (CASE2, 'wind'))),
    Claim(4, 'dsmc_psmc_track_wind_case2', 'DSMC and PSMC track under wind, NMPC does not (case 2)',
          'With the outperforming of DSMC, this latter and PSMC exhibit strong tracking ability against wind gusts',
          'Sec. 3.2, Fig. 5(a)-(d), (i)', ('dsmc', 'psmc', 'nmpc'),
          "larger of DSMC's and PSMC's max position error during the gusts over NMPC's", _LT1,
          _track_wind,
          wind=True, figures=((CASE2, 'tracking'), (CASE2, 'path3d'))),
    Claim(5, 'psmc_within_bounds', 'PSMC keeps its inputs within bounds (all cases)',
          'the PSMC control effort remains within a limits control', 'Sec. 3.2-3.3 and the abstract', ('psmc',),
          "PSMC's worst excess over eq. 28 of the optimiser's own first input before clipping, over the scenarios "
          '(fraction of the range)', _WITHIN, _psmc_bounds, note=_BY_CONSTRUCTION, basis='by construction'),
    Claim(6, 'dsmc_sat_deviates_wind_case2', 'DSMC with saturation deviates under wind (case 2)',
          'Figures 5(a) to 5(d) shows how the quadrotor deviates when it is controlled via the DSMC with saturation '
          'on inputs', 'Sec. 3.2, Fig. 5(a)-(d) (dash-dotted)', ('dsmc-sat', 'dsmc'),
          "saturated DSMC's max position error over the unsaturated DSMC's", Criterion('>', 1.5), _sat_deviates,
          wind=True, figures=((CASE2, 'tracking'),)),
    Claim(7, 'dsmc_limits_mismatch_case3', 'DSMC exceeds the input limits under model mismatch (case 3)',
          "it's observed that DSMC inputs exceeds the limitations on control inputs", 'Sec. 3.3, Fig. 6(e)-(h)',
          ('dsmc',), "DSMC's worst command excess over eq. 28 during the model mismatch (the mass/inertia "
          'variation and the input disturbance), any input (fraction of the range)', _EXCEEDS,
          lambda r: limit_excess(r, CASE3, range(4), ('mass_variation', 'input_disturbance')),
          figures=((CASE3, 'inputs'),)),
    Claim(8, 'nmpc_lowest_cee_table3', 'NMPC has the lowest control effort, CEE (Table 3)',
          'NMPC provides the lowest fluctuations and smoothness at control inputs which are revealed by the CEE '
          'values', 'Sec. 3, Table 3', ('nmpc', 'smc', 'ibc'),
          "largest over both Table 3 lines and the three torques of NMPC's CEE over the lower of SMC's and IBC's "
          "(the thrust's is fixed by the trajectory's climb for every law)", _LT1,
          _ratio_claim('nmpc', ('smc', 'ibc'), TABLE3, cee(TORQUES)), beside=('dsmc', 'psmc')),
    Claim(9, 'psmc_best_mismatch_case3', 'PSMC tracks best under model mismatch (case 3)',
          'As it can be seen the PSMC preserves its good tracking performance with small tracking errors',
          'Sec. 3.3, Fig. 6(a)-(d)', ('psmc', 'dsmc', 'nmpc'), "PSMC's PRMSE over the lower of DSMC's and NMPC's",
          _LT1, _ratio_claim('psmc', ('dsmc', 'nmpc'), (CASE3,), lambda m: m.get('prmse_cm', math.inf)),
          figures=((CASE3, 'error'),)),
    Claim(10, 'table3_nominal_small_errors', 'Without disturbances IBC, SMC and NMPC track the line with PRMSE '
          '< 0.06 cm and ARMSE < 0.09 deg', 'For the three controllers without disturbances, it can be noticed that '
          'the PRMSE and ARMSE values are less than 0.06 cm and 0.09 deg respectively', 'Sec. 3, Table 3',
          ('ibc', 'smc', 'nmpc'), 'largest of PRMSE / 0.06 cm and ARMSE (common flatness reference) / 0.09 deg '
          'over IBC, SMC, NMPC', Criterion('<', 1.0), _table3_small, beside=('dsmc', 'psmc')),
    Claim(11, 'table3_wind_smc_better', 'With disturbances SMC tracks better than IBC and NMPC (Table 3)',
          'in the presence of disturbances, the SMC outperforms the IBC and NMPC showing good tracking ability in '
          'terms of ARMSE and PRMSE', 'Sec. 3, Table 3', ('smc', 'ibc', 'nmpc'),
          "largest of SMC's PRMSE and ARMSE (common reference) over the lower of IBC's and NMPC's, on "
          'table3_line_wind', _LT1, _ratio_claim('smc', ('ibc', 'nmpc'), ('table3_line_wind',), tracking),
          beside=('dsmc',), wind=True),
    Claim(12, 'nmpc_slowest', 'NMPC has a higher computational burden than SMC and IBC (Table 3)',
          'Nevertheless, the NMPC shows a high computational burden compared to other controllers',
          'Sec. 3, Table 3', ('nmpc', 'smc', 'ibc'), "smallest over the Table 3 lines of NMPC's mean compute time per "
          "step over the higher of SMC's and IBC's", _GT1, _ratio_claim('nmpc', ('smc', 'ibc'), TABLE3, compute_ms,
                                                                         lower=False, worst_if_diverged=False),
          beside=('dsmc',), note='machine-dependent: compute time in process on the machine that flew the runs'),
    Claim(13, 'faster_response_case1', 'DSMC and PSMC respond faster than NMPC (case 1)',
          'In contrast, the DSMC and PSMC exhibit a response time faster than NMPC', 'Sec. 3.1, Fig. 3(a)-(d)',
          ('dsmc', 'psmc', 'nmpc'), "larger settling time of DSMC and PSMC minus NMPC's (s)",
          Criterion('<', 0.0, 's'), _faster_case1, figures=((CASE1, 'error'),)),
    Claim(14, 'psmc_less_chattering_case2', 'PSMC chatters less than DSMC under wind (case 2, roll and pitch)',
          'the PSMC control effort remains within a limits control, and has minimum chattering compared to DSMC',
          'Sec. 3.2, Fig. 5(f)-(g)', ('psmc', 'dsmc'), "larger over tau_x and tau_y of PSMC's CEE during the gusts "
          "over DSMC's (thrust and yaw beside)", _LT1, lambda r: _chatter(r, CASE2, 'wind'), wind=True,
          figures=((CASE2, 'inputs'),)),
    Claim(15, 'dsmc_limits_wind_case2', 'DSMC exceeds the roll/pitch torque limits under wind (case 2)',
          "Although, the DSMC's good tracking, it has a large control effort; more chattering phenomena and exceeds "
          'the control limits Figures 5(f) and 5(g)', 'Sec. 3.2, Fig. 5(f)-(g)', ('dsmc',),
          "smaller of DSMC's worst tau_x and tau_y command excess during the gusts (fraction of the range)",
          _EXCEEDS, lambda r: limit_excess(r, CASE2, (1, 2), ('wind',), agg=min), wind=True,
          figures=((CASE2, 'inputs'),)),
    Claim(16, 'psmc_outperforms_all', 'PSMC tracks better than every other controller under wind and mismatch',
          'under both wind turbulence and time-variant uncertainties, the PSMC outperforms the other controllers',
          'Abstract; Sec. 4', ('psmc', 'dsmc', 'nmpc', 'smc', 'ibc'),
          "largest over cases 2 and 3 of PSMC's PRMSE over the lowest of DSMC's, NMPC's, SMC's and IBC's", _LT1,
          _ratio_claim('psmc', ('dsmc', 'nmpc', 'smc', 'ibc'), (CASE2, CASE3), lambda m: m.get('prmse_cm', math.inf)),
          wind=True),
    Claim(17, 'nmpc_min_effort_wind_case2', 'NMPC has the lowest control effort under wind (case 2)',
          'As for the control effort, the NMPC has a minimum effort even in the presence of wind',
          'Sec. 3.2, Fig. 5(e)-(h)', ('nmpc', 'dsmc', 'psmc'), "largest over the four inputs of NMPC's CEE during the "
          "gusts over the lower of DSMC's and PSMC's", _LT1,
          _ratio_claim('nmpc', ('dsmc', 'psmc'), (CASE2,), cee(), 'wind'), wind=True),
    Claim(18, 'nmpc_lowest_cse_table3', 'NMPC has the lowest control signal energy, CSE (Table 3)',
          'the smallest CSE values with respect to u1, u2, u3, and u4 is determined based on the NMPC approach for '
          'both cases (with or without disturbances) compared to SMC and IBC', 'Sec. 3, Table 3',
          ('nmpc', 'smc', 'ibc'), "largest over both Table 3 lines and the three torques of NMPC's CSE over the "
          "lower of SMC's and IBC's (the thrust's CSE is m g squared per step for every law)", _LT1,
          _ratio_claim('nmpc', ('smc', 'ibc'), TABLE3, cse(TORQUES))),
    Claim(19, 'smc_highest_effort_table3', 'SMC has the highest control effort, CEE and CSE (Table 3)',
          'As a result of the chattering phenomena, the SMC approach has a high effort (CEE and CSE values) compared '
          'to the other controllers', 'Sec. 3, Table 3', ('smc', 'ibc', 'nmpc'),
          "smallest over both Table 3 lines of SMC's CEE and CSE of the three torques over the higher of IBC's and "
          "NMPC's (the thrust's are fixed by the trajectory for every law)", _GT1,
          _ratio_claim('smc', ('ibc', 'nmpc'), TABLE3, lambda m: cee(TORQUES)(m) + cse(TORQUES)(m), lower=False)),
    Claim(20, 'dsmc_more_chattering_case3', 'DSMC chatters more than PSMC under model mismatch (case 3)',
          'DSMC inputs exceeds the limitations on control inputs and has more chattering compared to PSMC in the '
          'presence of mismatched mass and inertia', 'Sec. 3.3, Fig. 6(e)-(h)', ('psmc', 'dsmc'),
          "largest over the four inputs of PSMC's CEE during the mass/inertia variation over DSMC's", _LT1,
          _ratio_claim('psmc', ('dsmc',), (CASE3,), cee(), 'mass_variation'), figures=((CASE3, 'inputs'),)),
    Claim(21, 'nmpc_within_bounds_case3', 'NMPC keeps its inputs within bounds under model mismatch (case 3)',
          'while NMPC and PSMC preserve the control inputs within bounded constraints', 'Sec. 3.3, Fig. 6(e)-(h)',
          ('nmpc',), "NMPC's worst excess over eq. 28 of the optimiser's own first input before clipping in case 3 "
          '(fraction of the range)', _WITHIN, lambda r: _psmc_bounds(r, 'nmpc', (CASE3,)), note=_BY_CONSTRUCTION,
          basis='by construction'),
)


CLAIMS_BY_ID = {c.id: c for c in CATALOGUE}
assert len(CLAIMS_BY_ID) == len(CATALOGUE) and [c.number for c in CATALOGUE] == list(range(1, len(CATALOGUE) + 1))

__all__ = ['CATALOGUE', 'CLAIMS_BY_ID', 'CONTROLLERS', 'Claim', 'Runs', 'SCENARIOS', 'SEED_INDEPENDENT',
           'PAPER_COUNTERPART', 'controller_of', 'diverged', 'rescued', 'INPUTS']

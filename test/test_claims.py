"""The claims catalogue: every claim on synthetic runs just either side of its criterion and,
for the comparisons, inside the equivalence margin; what the claims compare; deterministic
claims resting on one run; not tested and vacuous cases."""
import math

import pytest

from quad_psmc.analysis import claims as C
from quad_psmc.analysis.evaluation import evaluate, instance, index_runs, sentences
from quad_psmc.analysis.verdicts import EQUIVALENT, FAILS, HOLDS, INCONCLUSIVE, NOT_TESTED, VACUOUS

SPAN = C.SPAN
SEEDS = range(5)
C1, C2, C3, T3, T3W = C.SCENARIOS


def _m(scen, ctrl, seed=0, **kw):
    m = {'scenario': scen, 'mode': 'dsmc' if ctrl == 'dsmc-sat' else ctrl, 'gain_set': 'g', 'seed': seed,
         'steps': 100, 'run_status': 'finished', 'max_position_error_m': 0.1, 'prmse_cm': 1.0,
         'armse_common_deg': 0.01, 'settle_time_s': 1.0, 'cee': [1.0] * 4, 'cse': [1.0] * 4, 'rescues': 0,
         'bound_violations_cmd': {'worst_excess': [0.0] * 4, 'any_steps': 0}, 'compute_time_ms': {'mean': 1.0}}
    if ctrl == 'dsmc-sat':
        m['saturate'] = True
    m.update(kw)
    return m


def _exc(frac, idx):
    w = [0.0] * 4
    for j in idx:
        w[j] = frac * SPAN[j]
    return {'worst_excess': w, 'any_steps': 1 if frac > 0 else 0}


def _one_seed(n, v, s):  # noqa: C901 - one synthetic world per claim
    """Runs of seed ``s`` whose claim-``n`` statistic is ``v``."""
    if n == 1:
        return [_m(C1, 'dsmc', s, bound_violations_cmd=_exc(v, (2, 3)))]
    if n == 2:
        return [_m(C1, k, s, settle_time_s=v if k == 'nmpc' else 1.0) for k in ('dsmc', 'nmpc', 'psmc')]
    if n == 3:
        return [_m(C2, 'nmpc', s, phases={'wind': {'max_position_error_m': v}})]
    if n == 4:
        errs = {'dsmc': v, 'psmc': 0.5, 'nmpc': 1.0}
        return [_m(C2, k, s, phases={'wind': {'max_position_error_m': e}}) for k, e in errs.items()]
    if n in (5, 21):
        mode, scen = ('psmc', C.SCENARIOS) if n == 5 else ('nmpc', (C3,))
        return [_m(x, mode, s, bound_violations_raw=_exc(v, (1,))) for x in scen]
    if n == 6:
        return [_m(C2, 'dsmc', s, max_position_error_m=0.2, bound_violations_cmd=_exc(0.01, (1,))),
                _m(C2, 'dsmc-sat', s, max_position_error_m=0.2 * v)]
    if n == 7:
        return [_m(C3, 'dsmc', s, phases={'mass_variation': {'bound_violations_cmd': _exc(v, (0,))}})]
    if n in (8, 18):   # the torques decide (the thrust's element is beside); the wind line binds
        key = 'cee' if n == 8 else 'cse'
        vals = {'nmpc': [100.0] + [v] * 3, 'smc': [100.0] + [1.0] * 3, 'ibc': [100.0] + [2.0] * 3}
        return [_m(t, k, s, **{key: [x[0]] + [e * (1.0 if t == T3W or k != 'nmpc' else 0.9) for e in x[1:]]})
                for t in C.TABLE3 for k, x in vals.items()]
    if n in (9, 16):
        rivals = {'dsmc': 10.0, 'nmpc': 20.0} if n == 9 else {'dsmc': 10.0, 'nmpc': 20.0, 'smc': 30.0, 'ibc': 40.0}
        scen = (C3,) if n == 9 else (C2, C3)
        return [_m(x, k, s, prmse_cm=p) for x in scen for k, p in {'psmc': 10.0 * v, **rivals}.items()]
    if n == 10:
        return [_m(T3, k, s, prmse_cm=0.06 * v, armse_common_deg=0.0) for k in ('ibc', 'smc', 'nmpc')]
    if n == 11:
        vals = {'smc': (10.0 * v, 0.1), 'ibc': (10.0, 1.0), 'nmpc': (20.0, 2.0)}
        return [_m(T3W, k, s, prmse_cm=p, armse_common_deg=a) for k, (p, a) in vals.items()]
    if n == 12:        # the wind line binds (its ratio is the smaller)
        t = {'nmpc': v, 'smc': 1.0, 'ibc': 0.5}
        return [_m(x, k, s, compute_time_ms={'mean': ms * (1.1 if x == T3 and k == 'nmpc' else 1.0)})
                for x in C.TABLE3 for k, ms in t.items()]
    if n == 13:
        return [_m(C1, 'dsmc', s, settle_time_s=2.0 + v), _m(C1, 'psmc', s, settle_time_s=1.0),
                _m(C1, 'nmpc', s, settle_time_s=2.0)]
    if n == 14:
        return [_m(C2, 'psmc', s, phases={'wind': {'cee': [9.0, v, 0.1, 9.0]}}),
                _m(C2, 'dsmc', s, phases={'wind': {'cee': [1.0] * 4}})]
    if n == 15:
        return [_m(C2, 'dsmc', s, phases={'wind': {'bound_violations_cmd': _exc(v, (1, 2))}})]
    if n == 17:
        vals = {'nmpc': [v] * 4, 'dsmc': [1.0] * 4, 'psmc': [2.0] * 4}
        return [_m(C2, k, s, phases={'wind': {'cee': x}}) for k, x in vals.items()]
    if n == 19:        # the torques decide; the wind line binds
        vals = {'smc': v, 'ibc': 1.0, 'nmpc': 0.5}
        return [_m(t, k, s, cee=[1.0] + [x * (1.1 if t == T3 and k == 'smc' else 1.0)] * 3,
                   cse=[50.0] + [x * (1.1 if t == T3 and k == 'smc' else 1.0)] * 3)
                for t in C.TABLE3 for k, x in vals.items()]
    if n == 20:
        return [_m(C3, k, s, phases={'mass_variation': {'cee': [x] * 4}}) for k, x in (('psmc', v), ('dsmc', 1.0))]
    raise AssertionError(n)


def world(n, v, seeds=SEEDS):
    """The runs of ``seeds``; a scenario without a random element is flown at the first seed only."""
    runs = []
    for s in seeds:
        runs += [m for m in _one_seed(n, v, s) if m['scenario'] not in C.SEED_INDEPENDENT or s == min(seeds)]
    return runs


def verdict(n, v, seeds=SEEDS):
    c = C.CATALOGUE[n - 1]
    return evaluate(world(n, v, seeds), 'g', seeds, claims=[c], n_boot=500)[0]


def _sides(c):
    """(a value that meets the criterion, one that does not)."""
    cr = c.criterion
    if cr.op == 'in':
        lo, hi = cr.threshold
        return (lo + hi) / 2, hi * 1.2
    t = cr.threshold
    if t == 0:
        return (-0.5, 0.5) if cr.op == '<' else (0.5, -0.5)
    small, big = (t * 0.5, t * 2) if cr.margin is None else (t * (1 - 2 * cr.margin), t * (1 + 2 * cr.margin))
    return (small, big) if cr.op == '<' else (big, small)


def test_the_catalogue_holds_each_claim_once_in_the_papers_order():
    ids = [c.id for c in C.CATALOGUE]
    assert len(set(ids)) == len(ids) == 21
    assert [c.number for c in C.CATALOGUE] == list(range(1, 22))
    for c in C.CATALOGUE:
        assert c.paper and c.section and c.controllers and c.statistic, c.id


def test_claims_compare_the_controllers_the_paper_names():
    by = C.CLAIMS_BY_ID
    assert by['table3_nominal_small_errors'].controllers == ('ibc', 'smc', 'nmpc')
    assert set(by['table3_nominal_small_errors'].beside) == {'dsmc', 'psmc'}
    assert by['table3_wind_smc_better'].controllers == ('smc', 'ibc', 'nmpc')
    assert set(by['psmc_outperforms_all'].controllers) == set(C.CONTROLLERS) - {'dsmc-sat'}
    assert 'tau_x and tau_y' in by['psmc_less_chattering_case2'].statistic
    assert "over NMPC's" in by['dsmc_psmc_track_wind_case2'].statistic
    assert by['psmc_best_mismatch_case3'].criterion.margin == C.MARGIN


@pytest.mark.parametrize('c', C.CATALOGUE, ids=lambda c: f'{c.number}-{c.id}')
def test_each_claim_either_side_of_its_criterion(c):
    good, bad = _sides(c)
    v = verdict(c.number, good)
    assert v.verdict == HOLDS, (good, v.decision)
    assert math.isclose(v.decision.median, good, rel_tol=1e-9, abs_tol=1e-12)
    assert verdict(c.number, bad).verdict == FAILS
    if c.criterion.margin is not None:
        assert verdict(c.number, c.criterion.threshold * (1 + c.criterion.margin / 2)).verdict == EQUIVALENT
        assert verdict(c.number, c.criterion.threshold * (1 - c.criterion.margin / 2)).verdict == EQUIVALENT


@pytest.mark.parametrize('c', C.CATALOGUE, ids=lambda c: f'{c.number}-{c.id}')
def test_deterministic_claims_rest_on_one_run(c):
    """Claims read only scenarios without a random element: 5 seeds are one run, no interval."""
    d = verdict(c.number, _sides(c)[0]).decision
    if c.number in (1, 2, 10, 13):
        assert d.n_runs == 1 and d.ci_low is None and d.ci_high is None
    else:
        assert d.n_runs == len(SEEDS) and d.ci_low is not None


@pytest.mark.parametrize('c', C.CATALOGUE, ids=lambda c: f'{c.number}-{c.id}')
def test_each_claim_without_its_runs_is_not_tested(c):
    v = evaluate([_m(C1, 'ibc')], 'g', SEEDS, claims=[c], n_boot=200)[0]
    assert v.verdict == NOT_TESTED and v.decision.caveats


def test_inconclusive_when_the_seeds_straddle():
    runs = [m for s, v in zip(range(6), (0.8, 0.9, 1.0, 1.1, 1.2, 0.95)) for m in world(9, v, [s])]
    assert evaluate(runs, 'g', range(6), claims=[C.CATALOGUE[8]], n_boot=2000)[0].verdict == INCONCLUSIVE


def test_saturation_that_never_engaged_is_not_tested():
    runs = [_m(C2, 'dsmc', s, max_position_error_m=0.2) for s in SEEDS] + \
        [_m(C2, 'dsmc-sat', s, max_position_error_m=0.2) for s in SEEDS]
    v = evaluate(runs, 'g', SEEDS, claims=[C.CLAIMS_BY_ID['dsmc_sat_deviates_wind_case2']], n_boot=200)[0]
    assert v.verdict == NOT_TESTED and 'never engaged' in v.decision.caveats[0]


def test_a_diverged_dsmc_exceeds_its_limits_vacuously():
    runs = [_m(C1, 'dsmc', 0, max_position_error_m=50.0, bound_violations_cmd=_exc(0.5, (2, 3)))]
    v = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[0]], n_boot=200)[0]
    assert v.verdict == VACUOUS and 'DSMC diverged' in v.decision.caveats[-1]


def test_a_rescued_psmc_keeps_its_bounds_vacuously_and_rivals_that_diverge_make_wins_vacuous():
    runs = world(5, 0.0)
    for m in runs:
        if m['scenario'] == C3:
            m['rescues'] = 12
    assert evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[4]], n_boot=200)[0].verdict == VACUOUS
    runs = world(9, 0.5)
    for m in runs:
        if m['mode'] in ('dsmc', 'nmpc'):
            m['max_position_error_m'] = 99.0
    v = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[8]], n_boot=200)[0]
    assert v.verdict == VACUOUS and v.decision.median == 0.0


def test_the_claimed_controller_that_diverges_does_not_hold():
    runs = world(9, 0.5)
    for m in runs:
        if m['mode'] == 'psmc':
            m['run_status'] = 'fault: non-finite state'
    d = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[8]], n_boot=200)[0].decision
    assert d.verdict == FAILS and d.median >= 1e12


def test_a_minority_of_resting_runs_is_a_caveat_not_a_verdict():
    runs = world(9, 0.5)
    for m in runs:
        if m['mode'] == 'nmpc' and m['seed'] in (0, 1):
            m['max_position_error_m'] = 99.0
    d = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[8]], n_boot=200)[0].decision
    assert d.verdict == HOLDS and d.caveats == ['2 of 5 independent runs rest on diverged or rescued runs '
                                                '(nmpc diverged in case3_helix_mismatch)']


def test_wind_claims_are_decided_at_every_force_gain():
    runs = world(4, 0.8)
    runs += [dict(m, force_gain=0.1, phases={'wind': {'max_position_error_m': 1.5 if m['mode'] == 'dsmc' else 1.0}})
             for m in world(4, 0.8)]
    v = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[3]], n_boot=200)[0]
    assert v.verdict == HOLDS
    assert {g: d.verdict for g, d in v.by_wind_gain.items()} == {0.1: FAILS, 0.2: HOLDS}
    assert 'depends on the wind coupling' in v.decision.caveats[-1]
    rec = v.record()
    assert rec['by_wind_gain']['0.1']['verdict'] == FAILS and rec['median'] == pytest.approx(0.8)


def test_verdict_records_have_the_fields_of_verdicts_json():
    rec = verdict(10, 0.5).record()
    assert {'id', 'text', 'paper', 'controllers', 'statistic', 'n_runs', 'median', 'ci_low', 'ci_high', 'criterion',
            'verdict', 'caveats'} <= set(rec)
    assert rec['n_runs'] == 1 and rec['ci_low'] is None and rec['controllers'] == ['ibc', 'smc', 'nmpc']
    assert rec['paper']['section'] == 'Sec. 3, Table 3' and 'less than 0.06 cm' in rec['paper']['sentence']


def test_instances_fall_back_to_the_seed_independent_run_and_skip_unflown_controllers():
    runs = [_m(C1, 'dsmc', 0, settle_time_s=3.0), _m(C2, 'dsmc', 3)]
    idx = index_runs(runs)
    assert instance(idx, 'g', 3).get(C1, 'dsmc')['settle_time_s'] == 3.0
    assert instance(idx, 'g', 3).get(C2, 'nmpc') is None


def test_sentences_name_the_verdict_and_number_and_leave_out_the_untested():
    vs = evaluate(world(3, 0.5) + world(15, 0.0), 'g', SEEDS, n_boot=200)
    lines = sentences(vs, width=100)
    text = '\n'.join(lines).replace('\n  ', ' ')
    assert '- 3. NMPC deviates up to 0.4 m under wind (case 2) (Sec. 3.2, Fig. 5(a)-(b)): HOLDS (calibrated):' in text
    assert '- 15. DSMC exceeds the roll/pitch torque limits under wind (case 2) (Sec. 3.2, Fig. 5(f)-(g)): DOES NOT' \
        ' HOLD:' in text and '0 [0, 0] (n = 5)' in text       # a claim without a basis: no mark
    assert 'table3' not in text.lower()          # nothing on Table 3 was flown
    assert all(len(line) <= 100 for line in lines)


def test_a_worst_case_on_a_deterministic_scenario_rests_on_one_run():
    """Claim 12 over both Table 3 lines: when the plain line (no random element) gives the worst
    ratio at every seed, the statistic is one run's, not twenty independent ones."""
    runs = []
    for seed in SEEDS:
        runs += [m for m in _one_seed(12, 2.0, seed) if m['scenario'] != T3 or seed == 0]
    for m in runs:
        if m['scenario'] == T3 and m['mode'] == 'nmpc':
            m['compute_time_ms'] = {'mean': 1.5}          # 1.5 / 1.0 < 2.0 / 1.0: the plain line binds
    d = evaluate(runs, 'g', SEEDS, claims=[C.CLAIMS_BY_ID['nmpc_slowest']], n_boot=200)[0].decision
    assert d.n_runs == 1 and d.ci_low is None and d.median == 1.5


def test_a_missing_rival_makes_the_reading_missing_not_easier():
    """Claim 16 with SMC (the one rival PSMC loses to) absent: no reading, not a win."""
    runs = [m for m in world(16, 0.5) if m['mode'] != 'smc']
    for m in runs:
        if m['mode'] == 'psmc':
            m['prmse_cm'] = 5.0
    v = evaluate(runs, 'g', SEEDS, claims=[C.CLAIMS_BY_ID['psmc_outperforms_all']], n_boot=200)[0]
    assert v.verdict == NOT_TESTED


def test_claim_7_reads_the_whole_mismatch_and_shows_each_window():
    runs = [_m(C3, 'dsmc', s, phases={'mass_variation': {'bound_violations_cmd': _exc(0.0, (0,))},
                                      'input_disturbance': {'bound_violations_cmd': _exc(0.07, (1,))}})
            for s in SEEDS]
    v = evaluate(runs, 'g', SEEDS, claims=[C.CATALOGUE[6]], n_boot=200)[0]
    assert v.verdict == HOLDS and v.decision.median == pytest.approx(0.07)
    assert v.decision.beside == {'in mass_variation': 0.0, 'in input_disturbance': pytest.approx(0.07)}

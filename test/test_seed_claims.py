"""Verdicts over seeds (issue 13): every seed claim on synthetic runs just either side of its
criterion, claim 5 on a run whose optimiser input leaves the box while the command does not,
the bootstrap interval against a hand case, and 'inconclusive' when the interval straddles."""
import math

import numpy as np
import pytest

from quad_psmc.analysis import claims as C
from quad_psmc.analysis.bootstrap import bootstrap_ci

SPAN = C.u_span()
EPS = 0.02


def _m(scen, ctrl, **kw):
    m = {'scenario': scen, 'mode': 'dsmc' if ctrl == 'dsmc-sat' else ctrl, 'gain_set': 'g', 'seed': 0,
         'steps': 100, 'run_status': 'finished', 'max_position_error_m': 0.1, 'prmse_cm': 1.0, 'armse_deg': 0.01,
         'armse_common_deg': 0.01, 'settle_time_s': 1.0, 'cee': [1.0] * 4, 'cse': [1.0] * 4, 'rescues': 0,
         'bound_violations_cmd': {'worst_excess': [0.0] * 4, 'any_steps': 0},
         'compute_time_ms': {'mean': 1.0}}
    if ctrl == 'dsmc-sat':
        m['saturate'] = True
    m.update(kw)
    return m


def _exc(frac, idx):
    w = [0.0] * 4
    for j in idx:
        w[j] = frac * SPAN[j]
    return {'worst_excess': w, 'any_steps': 1 if frac > 0 else 0}


def _runs(number, v):
    """Runs of one seed whose claim-``number`` statistic is ``v``."""
    c1, c2, c3, t3, t3w = C.SCENARIOS
    if number == 1:
        return [_m(c1, 'dsmc', bound_violations_cmd=_exc(v, (2, 3)))]
    if number == 2:
        return [_m(c1, k, settle_time_s=v if k == 'nmpc' else 1.0) for k in ('dsmc', 'nmpc', 'psmc')]
    if number in (3, 4):
        ctrls = ('nmpc',) if number == 3 else ('dsmc', 'psmc')
        return [_m(c2, k, phases={'wind': {'max_position_error_m': v, 'cee': [1.0] * 4}}) for k in ctrls]
    if number == 5:
        return [_m(s, 'psmc', bound_violations_raw=_exc(v, (1,))) for s in C.SCENARIOS]
    if number == 6:
        return [_m(c2, 'dsmc', max_position_error_m=0.2), _m(c2, 'dsmc-sat', max_position_error_m=0.2 * v)]
    if number == 7:
        return [_m(c3, 'dsmc', phases={'mass_variation': {'bound_violations_cmd': _exc(v, (0,))}})]
    if number == 8:   # v = share of the 4 pairs NMPC wins: k pairs lost
        lost = round(4 * (1 - v))
        return [_m(t3, 'nmpc', cee=[1.0] * 4), _m(t3, 'dsmc', cee=[0.5] * lost + [2.0] * (4 - lost))]
    if number == 9:
        return [_m(c3, 'psmc', prmse_cm=10.0 * v), _m(c3, 'dsmc', prmse_cm=10.0), _m(c3, 'nmpc', prmse_cm=20.0)]
    if number == 10:
        return [_m(t3, k, prmse_cm=C.TABLE3_PRMSE_CM * v, armse_common_deg=0.0) for k in C.PAPER_CONTROLLERS]
    if number == 11:
        return [_m(t3w, 'smc', prmse_cm=10.0 * v, armse_common_deg=0.1), _m(t3w, 'nmpc', prmse_cm=10.0,
                                                                            armse_common_deg=1.0)]
    if number == 12:
        return [_m(s, 'nmpc', compute_time_ms={'mean': v}) for s in (t3, t3w)] + \
               [_m(s, 'dsmc', compute_time_ms={'mean': 1.0}) for s in (t3, t3w)]
    if number == 13:
        return [_m(c1, 'dsmc', settle_time_s=2.0 + v), _m(c1, 'psmc', settle_time_s=1.0),
                _m(c1, 'nmpc', settle_time_s=2.0)]
    if number == 14:
        return [_m(c2, 'psmc', phases={'wind': {'cee': [v, 0.1, 0.1, 0.1]}}),
                _m(c2, 'dsmc', phases={'wind': {'cee': [1.0] * 4}})]
    if number == 15:
        return [_m(c2, 'dsmc', phases={'wind': {'bound_violations_cmd': _exc(v, (1,))}})]
    raise AssertionError(number)


def _threshold(c):
    cr = c.criterion
    return cr.value if cr.op != 'in' else cr.value[1]


def _either_side(c):
    """(a value that holds, one that does not), just either side of the criterion."""
    t = _threshold(c)
    d = EPS * max(abs(t), 1e-3)
    if c.number == 8:
        return 1.0, 0.75
    if cr_op(c) == '<' or (cr_op(c) == 'in'):
        return t - d, t + d
    return t + d, t - d


def cr_op(c):
    return c.criterion.op


def test_every_claim_has_a_seed_statistic():
    assert sorted(c.number for c in C.SEED_CLAIMS) == list(range(1, 16))


@pytest.mark.parametrize('c', sorted(C.SEED_CLAIMS, key=lambda c: c.number), ids=lambda c: f'{c.number}-{c.id}')
def test_claim_either_side_of_its_criterion(c):
    good, bad = _either_side(c)
    for v, want in ((good, 'holds'), (bad, 'does not hold')):
        runs = _runs(c.number, v)
        value, _ = c.fn(C.seed_runs(C.index_runs(runs), 'g', 0))
        assert value == pytest.approx(v, rel=1e-9, abs=1e-12)
        seeds = list(range(5))
        many = [dict(m, seed=s) for s in seeds for m in runs]
        assert C.decide(c, C.index_runs(many), 'g', seeds, n_boot=500).verdict == want


def test_inconclusive_when_the_interval_straddles():
    c = next(c for c in C.SEED_CLAIMS if c.number == 4)
    runs = []
    for s, v in enumerate([0.1, 0.15, 0.19, 0.21, 0.25, 0.3, 0.12, 0.28]):
        runs += [dict(m, seed=s) for m in _runs(4, v)]
    sv = C.decide(c, C.index_runs(runs), 'g', range(8), n_boot=2000)
    assert sv.lo < C.WIND_TRACK_TOL_M < sv.hi and sv.verdict == 'inconclusive'


def test_claim5_decided_on_the_raw_input_not_on_the_clipped_command():
    c = next(c for c in C.SEED_CLAIMS if c.number == 5)
    runs = [_m(s, 'psmc', bound_violations_raw=_exc(0.2, (0,))) for s in C.SCENARIOS]   # cmd inside the box
    sv = C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100)
    assert sv.verdict == 'does not hold'
    assert any('by construction' in x for x in sv.caveats)
    assert C.decide(c, C.index_runs([_m(s, 'psmc') for s in C.SCENARIOS]), 'g', [0]).verdict == 'not tested'


def test_bootstrap_interval_hand_case():
    # two values: resamples are (a,a), (a,b), (b,a), (b,b) -> medians a, (a+b)/2, (a+b)/2, b
    lo, hi = bootstrap_ci([1.0, 3.0], np.median, 0.95, 20000, 0)
    assert (lo, hi) == (1.0, 3.0)
    lo, hi = bootstrap_ci([1.0, 3.0], np.median, 0.40, 20000, 0)
    assert lo == hi == 2.0
    assert bootstrap_ci([5.0], np.median) == (5.0, 5.0)
    assert all(math.isnan(v) for v in bootstrap_ci([], np.median))


def test_diverged_runs_count_as_extreme_and_trivial_wins_are_flagged():
    c = next(c for c in C.SEED_CLAIMS if c.number == 9)
    runs = [_m('case3_helix_mismatch', 'psmc', prmse_cm=20.0),
            _m('case3_helix_mismatch', 'dsmc', run_status='position error 11 m > 10 m', max_position_error_m=11.0),
            _m('case3_helix_mismatch', 'nmpc', max_position_error_m=12.0)]
    sv = C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100)
    assert sv.verdict == 'holds' and any('trivial win' in x for x in sv.caveats)


def test_vacuous_saturation_and_rescue_flags():
    c = next(c for c in C.SEED_CLAIMS if c.number == 6)
    runs = _runs(6, 2.0)
    sv = C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100)
    assert any('vacuous' in x for x in sv.caveats)
    runs[0]['rescues'] = 3
    assert C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100).rescued_seeds == [0]


def test_seed_independent_scenarios_stand_for_every_seed():
    runs = [dict(m, seed=0) for m in _runs(2, 1.0)]
    c = next(c for c in C.SEED_CLAIMS if c.number == 2)
    assert C.decide(c, C.index_runs(runs), 'g', range(4), n_boot=100).n == 4
    # a controller flown at fewer seeds (the MPCs) takes part only in its own seeds
    more = runs + [dict(m, seed=s) for s in (1, 2, 3) for m in _runs(2, 1.0) if m['mode'] == 'dsmc']
    assert C.decide(c, C.index_runs(more), 'g', range(4), n_boot=100).n == 1


def test_table3_disturbance_note_decided_by_thrust_ratio():
    c = next(c for c in C.SEED_CLAIMS if c.number == 11)
    runs = _runs(11, 0.5) + [_m('table3_line', 'nmpc', cse=[1.0] * 4)]
    runs[1]['cse'] = [1.0, 1, 1, 1]                      # the windy NMPC: the same RMS thrust
    sv = C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100)
    assert any('carried more than wind' in x for x in sv.caveats)
    runs[1]['cse'] = [1.33, 1, 1, 1]                     # like the paper's 60241 / 45407
    sv = C.decide(c, C.index_runs(runs), 'g', [0], n_boot=100)
    assert not any('carried more than wind' in x for x in sv.caveats)

"""Verdicts over tuning instances: the two-level bootstrap (tuning instance x evaluation seed) and
the rule "holds pooled and for at least 4 of the 5 instances, else depends on the tuning"."""
import json

import numpy as np
import pytest

from quad_psmc.analysis.bootstrap import bootstrap_ci, hierarchical_ci, hierarchical_resamples
from quad_psmc.analysis.claims import CATALOGUE
from quad_psmc.analysis.instances import (DEPENDS, HOLDS, INCONCLUSIVE, NOT_HOLDS, NOT_TESTED, instance_claims,
                                          instance_lines, instance_values, instance_verdict, interval_verdict,
                                          verdict_line)
from quad_psmc.study.run import StudyConfig, write

RNG = np.random.default_rng(7)


def _tight(centre, n=20, sd=0.01):
    return centre + sd * RNG.standard_normal(n)


def test_between_instance_spread_widens_the_interval():
    spread = [_tight(c) for c in (0.0, 1.0, 2.0, 3.0, 4.0)]
    lo, hi = hierarchical_ci(spread, np.mean, n_boot=4000)
    nlo, nhi = bootstrap_ci(np.concatenate(spread), np.mean, n_boot=4000)
    # the naive seed bootstrap sees 100 values (sd of the mean ~0.14); the instances' mean has sd
    # sqrt(2 / 5) = 0.63 when the five instances are what is resampled
    assert (hi - lo) > 3 * (nhi - nlo)
    assert hi - lo == pytest.approx(2 * 1.96 * np.sqrt(2 / 5), rel=0.25)
    same = [_tight(2.0, sd=1.0) for _ in range(5)]
    lo2, hi2 = hierarchical_ci(same, np.mean, n_boot=4000)
    nlo2, nhi2 = bootstrap_ci(np.concatenate(same), np.mean, n_boot=4000)
    assert 0.6 < (hi2 - lo2) / (nhi2 - nlo2) < 1.6       # no instance effect: about the naive width
    assert hierarchical_ci(spread, np.mean, n_boot=500, seed=3) == hierarchical_ci(spread, np.mean, n_boot=500, seed=3)
    assert hierarchical_ci([[5.0]], np.mean) == (5.0, 5.0)
    # instances of different sizes: each contributes only its own seeds to the pool (no padding value)
    assert hierarchical_ci([[1.0, 1.0], [3.0, 3.0, 3.0]], np.mean, level=0.95, n_boot=2000) == (1.0, 3.0)
    assert np.isnan(hierarchical_ci([[np.nan], []])[0])
    with pytest.raises(ValueError):
        hierarchical_ci(spread, level=1.0)


def test_resamples_draw_instances_then_their_seeds():
    res = hierarchical_resamples([[0.0, 0.0], [10.0, 10.0]], np.median, n_boot=2000)
    assert res.shape == (2000, 2) and set(np.unique(res)) == {0.0, 10.0}
    assert np.mean(res == 10.0) == pytest.approx(0.5, abs=0.03)
    # within an instance the seeds are resampled: {0, 1} gives means 0, 0.5 and 1 (1/4, 1/2, 1/4)
    res = hierarchical_resamples([[0.0, 1.0]], np.mean, n_boot=4000)
    assert [np.mean(res == v) for v in (0.0, 0.5, 1.0)] == pytest.approx([0.25, 0.5, 0.25], abs=0.03)


def test_interval_verdict():
    below = lambda x: x < 1.0  # noqa: E731
    assert interval_verdict(0.2, 0.5, 0.9, below) == HOLDS
    assert interval_verdict(1.2, 1.5, 1.9, below) == NOT_HOLDS
    assert interval_verdict(0.8, 0.95, 1.1, below) == INCONCLUSIVE
    assert interval_verdict(np.nan, 0.5, 0.9, below) == INCONCLUSIVE


def test_claim_holds_for_every_instance():
    v = instance_verdict([_tight(0.5) for _ in range(5)], lambda x: x < 1.0, n_boot=1000)
    assert v.verdict == HOLDS and v.pooled == HOLDS and v.per_instance == [HOLDS] * 5
    assert v.p_holds == 1.0 and v.p_ci == (1.0, 1.0) and v.n_instances == 5
    assert v.spread[0] == pytest.approx(0.5, abs=0.02) and v.spread[1] == pytest.approx(0.5, abs=0.02)
    assert 'holds for 5 of 5 instances, needs 4' in verdict_line('claim 9', v)


def test_claim_that_holds_for_three_of_five_depends_on_the_tuning():
    v = instance_verdict([_tight(c) for c in (0.5, 0.6, 0.7, 1.5, 1.6)], lambda x: x < 1.0, n_boot=1000)
    assert v.verdict == DEPENDS and v.per_instance.count(HOLDS) == 3 and v.per_instance.count(NOT_HOLDS) == 2
    assert v.p_holds == pytest.approx(0.6) and v.p_ci[0] < 0.6 < v.p_ci[1]
    assert v.spread == (pytest.approx(0.5, abs=0.02), pytest.approx(1.6, abs=0.02))


def test_claim_failing_everywhere_does_not_hold():
    v = instance_verdict([_tight(c) for c in (1.5, 1.6, 1.7, 1.8, 1.9)], lambda x: x < 1.0, n_boot=1000)
    assert v.verdict == NOT_HOLDS and v.p_holds == 0.0 and v.p_ci == (0.0, 0.0)


def test_four_of_five_instances_is_enough_three_is_not():
    wide = np.linspace(0.0, 2.1, 20)      # this instance's own interval straddles 1: inconclusive
    four = [_tight(0.5) for _ in range(4)] + [wide]
    v = instance_verdict(four, lambda x: x < 1.0, n_boot=1000)
    assert v.pooled == HOLDS and v.per_instance.count(HOLDS) == 4 and v.verdict == HOLDS
    three = [_tight(0.5) for _ in range(3)] + [wide, wide]
    v = instance_verdict(three, lambda x: x < 1.0, n_boot=1000)
    assert v.per_instance.count(HOLDS) == 3 and v.verdict == DEPENDS
    # with fewer instances than 4 every instance must agree
    v = instance_verdict([_tight(0.5), wide], lambda x: x < 1.0, n_boot=1000)
    assert v.min_instances == 2 and v.verdict == DEPENDS
    empty = instance_verdict([[], [np.nan]], lambda x: x < 1.0)     # no reading: not tested, not 'depends'
    assert empty.verdict == empty.pooled == NOT_TESTED and empty.n_instances == 0


def test_instance_values_group_rows_by_gain_set_and_seed():
    rows = [{'gain_set': g, 'seed': s, 'mode': m, 'prmse_cm': p}
            for g, base in (('tuned-s0', 1.0), ('tuned-s1', 10.0)) for s in (2, 0, 1)
            for m, p in (('psmc', base * (s + 1)), ('dsmc', 2 * base * (s + 1)))]
    rows.append({'gain_set': 'hand', 'seed': 0, 'mode': 'psmc', 'prmse_cm': 99.0})

    def ratio(rs):
        by = {r['mode']: r['prmse_cm'] for r in rs}
        return by['psmc'] / by['dsmc'] if 'dsmc' in by else None

    assert instance_values(rows, ['tuned-s0', 'tuned-s1'], ratio) == [[0.5, 0.5, 0.5], [0.5, 0.5, 0.5]]
    firsts = instance_values(rows, ['tuned-s1'], lambda rs: rs[0]['prmse_cm'])
    assert firsts == [[10.0, 20.0, 30.0]]                # seeds 0, 1, 2 in order
    assert instance_values(rows, ['hand'], ratio) == [[]]  # no DSMC row: the seed is dropped


def _claim3_runs(gain_set, devs):
    """NMPC's case-2 runs whose claim-3 statistic (max deviation in the gusts, m) is ``devs[seed]``."""
    return [{'scenario': 'case2_square_wind', 'mode': 'nmpc', 'gain_set': gain_set, 'seed': s, 'steps': 100,
             'run_status': 'finished', 'rescues': 0, 'max_position_error_m': 0.1, 'prmse_cm': 1.0,
             'phases': {'wind': {'max_position_error_m': d}}} for s, d in enumerate(devs)]


def test_catalogue_claims_decided_over_tuning_instances():
    claim3 = [c for c in CATALOGUE if c.number == 3]       # NMPC deviates by 0.2-0.8 m in case 2's gusts
    inside, outside = [0.5 + 0.01 * k for k in range(10)], [1.5 + 0.01 * k for k in range(10)]
    names = [f'tuned-s{i}' for i in range(5)]
    runs = [m for i, g in enumerate(names) for m in _claim3_runs(g, inside if i < 3 else outside)]
    runs += _claim3_runs('hand', outside)                      # not an instance: not read
    (c, v), = instance_claims(runs, names, claims=claim3, n_boot=500)
    assert c.number == 3 and v.verdict == DEPENDS and v.per_instance == [HOLDS] * 3 + [NOT_HOLDS] * 2
    assert v.p_holds == pytest.approx(0.6) and v.spread == (pytest.approx(0.545), pytest.approx(1.545))
    runs = [m for g in names for m in _claim3_runs(g, inside)]
    (c, v), = instance_claims(runs, names, claims=claim3, n_boot=500)
    assert v.verdict == HOLDS and v.n_instances == 5
    text = '\n'.join(instance_lines([(c, v)], names))
    assert '| 3 nmpc_wind_deviation_case2 | in [0.2, 0.8] m | holds |' in text and '5 of 5' in text
    # at another wind force gain the runs are not this claim's instances
    other = [dict(m, force_gain=0.4) for m in runs]
    assert instance_claims(other, names, claims=claim3, n_boot=100)[0][1].n_instances == 0


def test_the_study_report_has_the_instance_section_when_it_flies_instances(tmp_path):
    names = ['tuned-s0', 'tuned-s1']
    runs = [m for g in names for m in _claim3_runs(g, [0.5, 0.6, 0.55])]
    cfg = StudyConfig(out=tmp_path, runs=tmp_path / 'runs', seeds=[0, 1, 2], gain_sets=names, figures=False)
    write(cfg, [], runs, ['synthetic'], {})
    text = (tmp_path / 'REPORT.md').read_text().split('## Verdicts over tuning instances')[1]
    assert 'for at least 2 of the 2 instances' in text
    assert '| 3 nmpc_wind_deviation_case2 | in [0.2, 0.8] m | holds | 0.55 [0.5, 0.6] | 2 of 2 (needs 2) |' in text
    rec = json.loads((tmp_path / 'verdicts.json').read_text())['instances']
    assert rec['gain_sets'] == names and rec['claims'][2]['per_instance'] == ['holds', 'holds']
    # one instance is no comparison over instances: no section
    cfg = StudyConfig(out=tmp_path / 'one', runs=tmp_path / 'runs', seeds=[0, 1, 2], gain_sets=names[:1],
                      figures=False)
    write(cfg, [], runs, ['synthetic'], {})
    assert 'Verdicts over tuning instances' not in (tmp_path / 'one' / 'REPORT.md').read_text()

"""From readings to verdicts: criteria, the bootstrap interval against a hand case, the six
classes at their boundaries, one run without an interval, vacuous and not-tested readings."""
import numpy as np
import pytest

from quad_psmc.analysis.bootstrap import bootstrap_ci
from quad_psmc.analysis.verdicts import (DIVERGED_VALUE, EQUIVALENT, FAILS, HOLDS, INCONCLUSIVE, NOT_TESTED, VACUOUS,
                                         VERDICTS, Criterion, Reading, decide, independent_runs)


def _r(values, vacuous=()):
    return [Reading(v, runs=(('run', i),), vacuous='rival diverged' if i in vacuous else None)
            for i, v in enumerate(values)]


def test_criterion_texts_and_checks():
    assert Criterion('<', 1.0, margin=0.05).text() == '< 1 (equivalent within +/-5%)'
    assert Criterion('in', (0.2, 0.8), 'm').text() == 'in [0.2, 0.8] m'
    assert Criterion('>', 0.001).meets(0.002) and not Criterion('>', 0.001).meets(0.001)
    assert Criterion('in', (0.2, 0.8)).meets(0.8) and not Criterion('in', (0.2, 0.8)).meets(0.81)
    assert Criterion('<', 2.0, margin=0.1).band() == pytest.approx((1.8, 2.2))
    for bad in (dict(op='<=', threshold=1.0), dict(op='in', threshold=1.0), dict(op='<', threshold=(0, 1)),
                dict(op='<', threshold=0.0, margin=0.05), dict(op='in', threshold=(0, 1), margin=0.05),
                dict(op='<', threshold=1.0, margin=1.5)):
        with pytest.raises(ValueError):
            Criterion(**bad)


def test_interval_is_the_percentile_bootstrap_of_the_median():
    x = [0.8, 0.85, 0.9, 0.92, 0.95, 0.7, 0.88]
    d = decide(_r(x), Criterion('<', 1.0), n_boot=3000, boot_seed=4)
    assert (d.ci_low, d.ci_high) == bootstrap_ci(x, np.median, 0.95, 3000, 4)
    assert d.median == pytest.approx(0.88) and d.n_runs == 7 and d.verdict == HOLDS


@pytest.mark.parametrize('values, verdict', [
    ([0.90, 0.91, 0.92, 0.93], HOLDS),
    ([1.10, 1.11, 1.12, 1.13], FAILS),
    ([0.97, 0.98, 1.02, 1.03], EQUIVALENT),      # 90 % interval inside [0.95, 1.05]
    ([0.90, 0.98, 1.02, 1.10], INCONCLUSIVE),    # straddles 1, leaves the margin
    ([1.00, 1.00, 1.00, 1.00], EQUIVALENT),
])
def test_classes_of_a_ratio_claim(values, verdict):
    assert decide(_r(values), Criterion('<', 1.0, margin=0.05), n_boot=2000).verdict == verdict


def test_without_a_margin_a_value_on_the_threshold_is_inconclusive_and_the_interval_decides():
    assert decide(_r([1.0, 1.0]), Criterion('<', 1.0)).verdict == INCONCLUSIVE
    assert decide(_r([0.5, 0.6, 1.5]), Criterion('<', 1.0), n_boot=2000).verdict == INCONCLUSIVE
    assert decide(_r([0.1, 0.3, 0.5, 0.9]), Criterion('in', (0.2, 0.8)), n_boot=2000).verdict == INCONCLUSIVE
    assert decide(_r([0.9, 1.0, 1.1]), Criterion('in', (0.2, 0.8))).verdict == FAILS


def test_one_run_decides_by_its_value_without_an_interval():
    one = [Reading(0.5, runs=(('case1', 'dsmc'),)) for _ in range(20)]   # 20 seeds, the same run
    assert independent_runs(one) == 1
    d = decide(one, Criterion('<', 1.0, margin=0.05))
    assert (d.verdict, d.n_runs, d.median, d.ci_low, d.ci_high) == (HOLDS, 1, 0.5, None, None)
    assert decide(one[:1], Criterion('>', 1.0)).verdict == FAILS
    assert decide([Reading(1.02, runs=('a',))], Criterion('<', 1.0, margin=0.05)).verdict == EQUIVALENT


def test_diverged_values_are_the_worst_and_nan_counts_on_the_failing_side():
    d = decide(_r([0.5, np.inf, np.nan, 1e15]), Criterion('<', 1.0), n_boot=500)
    assert d.values[1:] == [DIVERGED_VALUE] * 3 and d.verdict == INCONCLUSIVE   # one good run of four
    d = decide(_r([5.0, 6.0, np.nan]), Criterion('>', 1.0), n_boot=500)       # a '>' claim: NaN is low
    assert d.values[2] == -DIVERGED_VALUE and d.verdict == INCONCLUSIVE
    assert decide(_r([np.nan] * 3), Criterion('>', 1.0), n_boot=500).verdict == FAILS


def test_a_repeated_run_is_one_sample_and_missing_seeds_are_said():
    same = [Reading(0.5, runs=('one',)) for _ in range(5)] + [Reading(0.7, runs=('two',))]
    d = decide(same + [Reading()], Criterion('<', 1.0), n_boot=500)
    assert d.n_runs == 2 and sorted(d.values) == [0.5, 0.7]
    assert d.caveats == ['1 of 7 seeds have no reading (a run it needs is missing)']


def test_missing_and_untested_readings():
    assert decide([Reading(), Reading()], Criterion('<', 1.0)).verdict == NOT_TESTED
    r = [Reading(1.0, runs=(i,), not_tested='saturation never engaged') for i in range(3)]
    d = decide(r, Criterion('>', 1.5))
    assert d.verdict == NOT_TESTED and d.caveats == ['saturation never engaged']
    d = decide(r + [Reading(2.0, runs=(9,))], Criterion('>', 1.5))
    assert d.verdict == HOLDS and d.n_runs == 1 and '3 of 4 readings left out' in d.caveats[-1]


def test_vacuous_from_half_of_the_runs_on():
    c = Criterion('<', 1.0)
    assert decide(_r([0.5] * 4, vacuous={0, 1}), c).verdict == VACUOUS
    d = decide(_r([0.5] * 4, vacuous={0}), c)
    assert d.verdict == HOLDS and d.caveats == ['1 of 4 independent runs rest on diverged or rescued runs '
                                                '(rival diverged)']
    assert decide(_r([2.0] * 4, vacuous={0, 1, 2, 3}), c).verdict == FAILS    # only a holding claim is vacuous


def test_every_class_is_defined_for_the_report():
    assert list(VERDICTS) == [HOLDS, FAILS, EQUIVALENT, INCONCLUSIVE, NOT_TESTED, VACUOUS]

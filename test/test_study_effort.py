"""The effort-weight sensitivity section: which sets it compares, and what it counts as a change."""
from types import SimpleNamespace

from quad_psmc.analysis.verdicts import NOT_TESTED
from quad_psmc.study.effort import EFFORT_CLAIMS, effort_lines, weight_sets


def _v(number: int, verdict: str, median=None):
    claim = SimpleNamespace(number=number, text=f'claim {number}', criterion=SimpleNamespace(unit=''))
    return SimpleNamespace(claim=claim, verdict=verdict, decision=SimpleNamespace(verdict=verdict, median=median))


def test_the_sets_compared_are_seed_0_at_each_weight():
    assert weight_sets(['tuned', 'hand', 'tuned-s0', 'tuned-s1']) == []      # one weight only
    assert weight_sets(['tuned-w0', 'tuned-w30']) == []                     # no default-weight set
    assert weight_sets(['tuned-w30', 'tuned-s0', 'tuned-w0']) == [(0.0, 'tuned-w0'), (10.0, 'tuned-s0'),
                                                                  (30.0, 'tuned-w30')]
    assert effort_lines({'tuned-s0': [_v(14, 'holds')]}) == []


def test_a_change_is_two_decided_verdicts_that_differ():
    assert 14 in EFFORT_CLAIMS and 9 not in EFFORT_CLAIMS
    table = {'tuned-w0': [_v(14, 'holds', 0.5), _v(9, 'holds', 0.9), _v(6, NOT_TESTED)],
             'tuned-s0': [_v(14, 'holds', 0.6), _v(9, 'holds', 0.95), _v(6, NOT_TESTED)],
             'tuned-w30': [_v(14, 'does not hold', 1.2), _v(9, 'holds', 0.97), _v(6, 'holds', 0.1)]}
    lines = effort_lines(table)
    text = '\n'.join(lines)
    assert '1 of the 2 claims decided for two or more weights change verdict: 14; 1 of them read effort' in text
    rows = {ln.split(' | ')[0]: ln for ln in lines if ln.startswith('| ') and ln[2].isdigit()}
    assert rows['| 14'].endswith('| **yes** |') and '| yes |' in rows['| 14']
    assert '**holds** (0.5) | **holds** (0.6) | **does not hold** (1.2)' in rows['| 14']
    assert rows['| 9'].endswith('| no |') and '| no |' in rows['| 9']
    # decided for one weight only: no change can be seen
    assert rows['| 6'].endswith('| - |')
    assert list(rows) == ['| 6', '| 9', '| 14']

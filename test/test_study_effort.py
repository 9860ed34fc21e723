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


def test_other_studies_in_the_folder_are_compared_verdict_by_verdict(tmp_path):
    import json

    from quad_psmc.study.companions import companion_lines
    assert companion_lines(tmp_path, {}) == []
    sub = tmp_path / 'hand-20-39'
    sub.mkdir()
    (sub / 'verdicts.json').write_text(json.dumps({'verdicts': {'hand': [
        {'number': 9, 'verdict': 'does not hold'}, {'number': 14, 'verdict': 'holds'},
        {'number': 6, 'verdict': NOT_TESTED}]}}))
    (sub / 'study.json').write_text(json.dumps({'config': {'seeds': list(range(20, 40)), 'engine': 'inproc',
                                                           'wind_gains': []}}))
    (tmp_path / 'figures').mkdir()            # a folder without verdicts is not a study
    table = {'tuned': [_v(9, 'holds')], 'hand': [_v(9, 'holds'), _v(14, 'holds'), _v(6, 'holds')]}
    lines = companion_lines(tmp_path, table)
    assert lines[2] == ('- [`hand-20-39/`](hand-20-39/REPORT.md): gain sets `hand`; seeds 20-39; engine inproc; '
                        'no other wind gains.')
    assert lines[3] == '  - `hand`: 1 of the 2 claims decided in both differ: 9 (holds here, does not hold there).'
    assert len(lines) == 4                    # `tuned` is not in the other study
    assert 'decided by code' not in lines[2]
    (sub / 'study.json').write_text(json.dumps({'config': None, 'code_revision': 'abc'}))
    assert companion_lines(tmp_path, table, 'def')[2].endswith('seeds ?; engine ?; decided by code abc '
                                                               '(this report: def).')
    # a malformed folder gets one line and never stops the report
    for bad in ('{not json', '{"verdicts": {"hand": [{"verdict": "holds"}]}}', '{"verdicts": {"hand": null}}',
                '[]'):
        (sub / 'verdicts.json').write_text(bad)
        out = companion_lines(tmp_path, table)
        assert len(out) == 3 and 'could not be read' in out[2], bad

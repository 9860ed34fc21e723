"""The report over seeds from campaign folders (issue 13): sections, verdict tables per gain set,
sensitivity at two force gains, the rescue table, and the changed-verdict list against an old report."""
import subprocess
import sys

import pytest

from quad_psmc.analysis import study

OLD = """## Claims

### Gain set `tuned`

| # | claim (paper) | verdict | numbers | criterion | figures |
|---|---|---|---|---|---|
| 4 | DSMC and PSMC track under wind (case 2) | **holds** | x | y | z |
| 15 | DSMC exceeds the roll/pitch torque limits under wind (case 2) | **holds** | x | y | z |

## Table 3
"""


def test_force_gain_parsed_from_overrides():
    assert study.force_gain_of('duration=1.0;wind.force_gain=[0.1,0.1,0.1]') == 0.1
    assert study.force_gain_of('wind.force_gain=0.4') == 0.4
    assert study.force_gain_of('') == study.DEFAULT_GAIN


def test_old_verdicts_parsed():
    assert study.old_verdicts(OLD) == {'tuned': {4: 'holds', 15: 'holds'}}


def _campaign(out, *param):
    cmd = [sys.executable, '-m', 'quad_psmc.cli.campaign', '--scenarios', 'case2_square_wind,table3_line',
           '--modes', 'dsmc', '--gain-sets', 'hand', '--seeds', '0-1', '--workers', '1', '--out', str(out),
           '--param', 'duration=1.5', '--param', 'wind.t_on=0.5', '--param', 'wind.t_off=1.5']
    for p in param:
        cmd += ['--param', p]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr


@pytest.mark.timeout(600)
def test_report_from_campaigns(tmp_path):
    _campaign(tmp_path / 'base')
    _campaign(tmp_path / 'g01', 'wind.force_gain=0.1')
    (tmp_path / 'old.md').write_text(OLD)
    out = tmp_path / 'report' / 'REPORT.md'
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.study_report', '--campaign', str(tmp_path / 'base'),
                        str(tmp_path / 'g01'), '--tuning', str(tmp_path / 'none'), '--old', str(tmp_path / 'old.md'),
                        '--out', str(out), '--note', 'a test note'], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    for s in ('## Verdicts', '### Gain set `hand`', '## Sensitivity to the wind coupling', '0.1 N s/m',
              '## Rescues and solver fallbacks', '## Attitude error against one reference', 'a test note',
              '## Verdicts changed from the one-seed report', 'calibrated, not tested', 'evaluation seeds 0, 1'):
        assert s in text, s
    # claim 15 (DSMC exceeds the torque limits in the gusts) on 1.5 s runs: decided over 2 seeds
    row = next(ln for ln in text.splitlines() if ln.startswith('| 15 |') and 'N s/m' not in ln)
    assert '(2)' in row
    assert (out.parent / 'verdicts.json').is_file()
    # the one-seed `tuned` (today's `hand`) said claim 4 holds; here DSMC alone is no decision (no PSMC run)
    changed = text.split('## Verdicts changed from the one-seed report')[1]
    assert '`tuned` -> `hand`' in changed and 'claim 4' in changed and '**not tested**' in changed

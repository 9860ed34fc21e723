"""The study under a realism profile (docs/realism.md): every seed flown when the sensors draw
from it, each seed a run of its own for the claims, and the report section beside the ideal
study: every verdict of both, decided by the same code, and each controller's NEES and chattering."""
import json

import pytest

from quad_psmc.analysis.claims import SEED_INDEPENDENT, run_id
from quad_psmc.cli import study as cli
from quad_psmc.study import plan as P


def test_a_noisy_profile_flies_every_seed_of_every_scenario():
    noisy = P.folders(['dsmc'], ['hand'], [0, 1, 2], [], overrides={'realism': 'realistic'})
    specs = noisy[0].plan.specs
    for scen in {s.scenario for s in specs}:
        assert sorted(s.seed for s in specs if s.scenario == scen) == [0, 1, 2], scen
    assert all(s.overrides == 'realism="realistic"' for f in noisy for s in f.plan.specs if f.name == 'main')
    lag_only = P.folders(['dsmc'], ['hand'], [0, 1, 2], [], overrides={
        'realism': {'base': 'ideal', 'actuators': {'motor_tau_s': 0.02}}})[0].plan.specs
    for scen in SEED_INDEPENDENT:          # nothing random: one run stands for every seed, as ideal
        assert [s.seed for s in lag_only if s.scenario == scen] == [0]
    a = {'scenario': 'table3_line', 'mode': 'dsmc', 'gain_set': 'hand', 'seed': 0}
    assert run_id(a) == run_id(dict(a, seed=1))                              # the same run
    assert run_id(dict(a, realism_seeded=True)) != run_id(dict(a, seed=1, realism_seeded=True))


@pytest.mark.timeout(900)
def test_the_realistic_study_beside_the_ideal_one(tmp_path):
    base = ['--modes', 'dsmc', '--seeds', '1', '--gain-sets', 'hand', '--wind-gains', '', '--workers', '2',
            '--no-figures', '--tuning', str(tmp_path / 'none')]
    ideal, real = tmp_path / 'ideal', tmp_path / 'real'
    assert cli.main(['--out', str(ideal), '--runs', str(tmp_path / 'runs-ideal')] + base) == 0
    assert cli.main(['--out', str(real), '--runs', str(tmp_path / 'runs-real'), '--realism', 'realistic',
                     '--ideal', str(ideal)] + base) == 0
    text = (real / 'REPORT.md').read_text()
    assert '# The study under the `realistic` realism profile' in text
    section = text.split("## The ideal study against `realistic`")[1].split('\n## ')[0]
    v_ideal = {r['id']: r for r in json.loads((ideal / 'verdicts.json').read_text())['verdicts']['hand']}
    v_real = {r['id']: r for r in json.loads((real / 'verdicts.json').read_text())['verdicts']['hand']}
    # every claim has its row, with both studies' verdicts as their own reports give them
    changed = [i for i in v_real if 'not tested' not in (v_ideal[i]['verdict'], v_real[i]['verdict'])
               and v_ideal[i]['verdict'] != v_real[i]['verdict']]
    decided = sum('not tested' not in (v_ideal[i]['verdict'], v_real[i]['verdict']) for i in v_real)
    assert f'{len(changed)} of the {decided} verdicts decided in both studies change' in section
    for i, r in v_real.items():
        row = next(ln for ln in section.splitlines() if ln.startswith(f"| {r['number']} | {r['text']} |"))
        assert f"**{v_ideal[i]['verdict']}**" in row.split('|')[4] and f"**{r['verdict']}**" in row.split('|')[5]
        assert ('**yes**' in row) == (i in changed)
    # the tuned DSMC-like hand set under 25 ms of lag and a step of delay: its runs and the estimator
    rows = [ln for ln in section.splitlines() if ln.startswith('| case2_square_wind | dsmc |')]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].split('|')[1:-1]]
    assert cells[2] == '1 (0)' and cells[3] in ('1 (0)', '1 (1)')
    if cells[3] == '1 (1)':          # a diverged run: no estimator numbers
        assert cells[6] == cells[7] == cells[9] == '-'
    else:
        assert float(cells[6]) > 0 and float(cells[9]) > 0   # the estimator's pose NEES, its error in mm
    from quad_psmc.study.runs import load_table
    real_rows = load_table(real / 'runs-main.csv.gz')
    assert {r['overrides'] for r in real_rows} == {'realism="realistic"'}
    assert all(r['realism'] == 'realistic' and r['realism_seeded'] for r in real_rows)
    assert all(r['estimator']['pose_mean'] > 0 for r in real_rows if r.get('estimator'))
    # without the ideal study the section says so, in one line
    assert cli.main(['--out', str(tmp_path / 'alone'), '--runs', str(tmp_path / 'runs-real'), '--realism',
                     'realistic', '--ideal', str(tmp_path / 'nothing'), '--report-only'] + base) == 0
    alone = (tmp_path / 'alone' / 'REPORT.md').read_text()
    assert "No ideal study's runs in" in alone.split("## The ideal study against `realistic`")[1]


def test_ideal_goes_with_realism(capsys):
    assert cli.main(['--out', '/tmp/x', '--ideal', '/tmp/y']) == 2
    assert capsys.readouterr().err.strip() == 'study: error: --ideal goes with --realism'
    assert cli.main(['--out', '/tmp/x', '--realism', 'nope']) == 2
    assert "unknown realism profile 'nope'" in capsys.readouterr().err

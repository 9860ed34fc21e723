"""The study command: its campaign plan, a small study flown end to end in process, and the
same report regenerated from the run tables it keeps (no campaign folders)."""
import json

import pytest

from quad_psmc.analysis.claims import SEED_INDEPENDENT
from quad_psmc.analysis.metrics import flatten, unflatten
from quad_psmc.cli import study as cli
from quad_psmc.study import plan as P
from quad_psmc.study.runs import force_gain_of, load_table


def test_plan_folders_seeds_and_aliases():
    fs = P.folders(['dsmc', 'smc'], ['hand', 'paper'], [0, 1, 2], [0.1])
    assert [f.name for f in fs] == ['main', 'sat', 'wind-0.1', 'wind-0.1-sat']
    main = fs[0]
    assert main.aliases == {'smc': {'paper': 'hand'}}       # SMC's paper set is its hand set: flown once
    smc = [s for s in main.plan.specs if s.mode == 'smc']
    assert {s.gain_set for s in smc} == {'hand'}
    for scen in {s.scenario for s in smc}:
        seeds = sorted(s.seed for s in smc if s.scenario == scen)
        assert seeds == ([0] if scen in SEED_INDEPENDENT else [0, 1, 2]), scen
    assert len(smc) == 2 * 1 + 3 * 3
    assert {s.overrides for s in fs[1].plan.specs} == {'controller.dsmc.saturate=true'}
    wind = fs[2].plan.specs
    assert {s.scenario for s in wind} == {'case2_square_wind', 'table3_line_wind'}
    assert {s.gain_set for s in wind} == {'hand'} and all('wind.force_gain=[0.1,0.1,0.1]' in s.overrides
                                                          for s in wind)
    runs = [{'mode': 'smc', 'gain_set': 'hand', 'scenario': 'x', 'seed': 0}]
    assert P.with_aliases(runs, main.aliases)[1] == {**runs[0], 'gain_set': 'paper', 'aliased_from': 'hand'}


def test_force_gain_from_overrides_and_tables_round_trip():
    assert force_gain_of('duration=1.0;wind.force_gain=[0.1,0.1,0.1]') == 0.1
    assert force_gain_of('') == 0.2
    m = {'cse': [1.0, 2.0, 3.0, 4.0], 'phases': {'wind': {'window_s': [10.0, 30.0], 'cee': [0.5, 0, 1, 2],
                                                         'steps': 2000}},
         'solver_status_counts': {'Solve_Succeeded': 10}, 'saturate': True, 'run_status': 'finished'}
    assert unflatten({k: str(v) for k, v in flatten(m).items()}) == m


@pytest.mark.timeout(900)
def test_a_small_study_end_to_end_and_again_from_its_tables(tmp_path, capsys):
    out, runs = tmp_path / 'report', tmp_path / 'runs'
    args = ['--out', str(out), '--runs', str(runs), '--modes', 'dsmc', '--seeds', '0-1', '--gain-sets', 'hand',
            '--wind-gains', '', '--workers', '2', '--no-figures', '--tuning', str(tmp_path / 'none')]
    assert cli.main(args) == 0
    text = (out / 'REPORT.md').read_text()
    for s in ('## How to read the verdicts', '## The claims at a glance', '## Gain set `hand`',
              '## Table 3 beside the paper', '## Chattering',
              '## Rescues and solver fallbacks', '| *vacuous* |', 'calibrated, not tested'):
        assert s in text, s
    doc = json.loads((out / 'verdicts.json').read_text())
    hand = {r['id']: r for r in doc['verdicts']['hand']}
    assert len(hand) == 21
    c1 = hand['dsmc_torque_limits_case1']          # case 1 has no random element: one run
    assert c1['n_runs'] == 1 and c1['ci_low'] is None and c1['verdict'] in ('holds', 'does not hold')
    assert hand['dsmc_limits_wind_case2']['n_runs'] == 2     # decided over the two seeds' gusts
    assert hand['psmc_within_bounds']['verdict'] == 'not tested'      # no PSMC flown
    rows = load_table(out / 'runs-main.csv')
    assert len(rows) == 2 + 3 * 2 and {r['mode'] for r in rows} == {'dsmc'}
    # the same report from the run tables alone (the campaign folders gone); the changed-verdict list
    # compares with the verdicts.json there
    first = [(r['id'], r['verdict'], r['median'], r['n_runs']) for r in hand.values()]
    (out / 'verdicts.json').write_text(json.dumps({'verdicts': {'hand': [dict(r, verdict='vacuous') if r is c1 else r
                                                                         for r in hand.values()]}}))
    for d in runs.iterdir():
        for f in (d / 'runs').glob('*/metrics.json'):
            f.unlink()
        (d / 'runs').rename(d / 'gone')
    assert cli.main(args + ['--report-only']) == 0
    again = json.loads((out / 'verdicts.json').read_text())['verdicts']['hand']
    assert [(r['id'], r['verdict'], r['median'], r['n_runs']) for r in again] == first
    changed = (out / 'REPORT.md').read_text().split('## Verdicts changed since the previous report')[1]
    assert 'claim 1 (DSMC exceeds the pitch and yaw torque limits in case 1): **vacuous**' in changed


def test_bad_arguments_are_one_line_errors(capsys):
    assert cli.main(['--out', '/tmp/x', '--wind-gains', 'abc']) == 2
    err = capsys.readouterr().err.strip()
    assert err == "study: error: --wind-gains 'abc': expected numbers (N s/m), e.g. 0.05,0.1"
    assert cli.main(['--out', '/tmp/x', '--modes', 'pid']) == 2
    assert 'unknown mode' in capsys.readouterr().err

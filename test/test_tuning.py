"""Tuning (issue 13): search spaces hold the paper's Table 2 and the hand set, the objective's
parts, and reproducibility (same seed and budget -> same trials and same tuned.yaml)."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from quad_psmc.controllers import MODES
from quad_psmc.controllers.search import Range, apply_values, outside, values_of
from quad_psmc.io.config import GAIN_SETS, gain_set, load_params_file
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.output import file_gains, header_lines, render
from quad_psmc.tuning.study import check_space, search_space
from quad_psmc.tuning.training import EVALUATION_SEEDS, TRAINING, TRAINING_SEEDS

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('mode', list(MODES))
def test_space_holds_paper_and_hand_values(mode):
    assert check_space(mode) == []
    space = search_space(mode)
    assert space and all(isinstance(r, Range) for r in space.values())
    # the point of the paper's values, applied to the hand base, is the paper's value on every searched gain
    paper = gain_set('paper', mode)
    g = apply_values(gain_set('hand', mode), space, values_of(paper, space))
    for r in space.values():
        assert g[r.key] == paper[r.key] or all(g[r.key][i] == paper[r.key][i] for i in r.index)


def test_outside_detects_out_of_range_and_split_groups():
    space = {'a_xy': Range('a', (0, 1), 1.0, 10.0), 'b': Range('b', None, 0.1, 1.0, log=False)}
    assert outside({'a': [2.0, 2.0, 0], 'b': 0.5}, space) == []
    assert any('outside' in s for s in outside({'a': [20.0, 20.0, 0], 'b': 0.5}, space))
    assert any('differ' in s for s in outside({'a': [2.0, 3.0, 0], 'b': 0.5}, space))
    assert any('outside' in s for s in outside({'a': [2.0, 2.0, 0], 'b': 0.05}, space))


def test_table2_dsmc_lambda_outside_a_narrow_space_is_reported(monkeypatch):
    import quad_psmc.controllers.dsmc as d
    monkeypatch.setitem(d.SEARCH_SPACE, 'lambda_xy', Range('lambda', (0, 1), 0.5, 50.0))
    assert any('paper: lambda_xy: 71 outside' in s for s in check_space('dsmc'))


def test_training_and_evaluation_seeds_disjoint():
    used = {s for t in TRAINING for s in t.seeds}
    assert used <= set(TRAINING_SEEDS) and not used & set(EVALUATION_SEEDS)
    assert [t.name for t in TRAINING] == ['case1_figure8', 'case2_square_wind', 'case3_helix_mismatch',
                                          'table3_line', 'table3_line_wind']


def test_hand_is_a_registered_gain_set_equal_to_the_pre_tuning_values():
    assert 'hand' in GAIN_SETS
    hand = load_params_file(ROOT / 'config' / 'controllers' / 'hand.yaml')
    assert hand['dsmc.lambda'] == [2.0, 2.0, 3.0, 15.0, 15.0, 3.0]
    assert hand['psmc.Ws'] == [10.0, 10.0, 10.0, 0.1, 0.1, 1.0]


def _row(**kw):
    r = {'scenario': 's', 'status': 'finished', 'prmse_cm': 5.0, 'steps': 100,
         **{f'cee.{u}': 0.0 for u in ('T', 'tau_x', 'tau_y', 'tau_z')}, 'bound_violations_applied.any_steps': 0}
    r.update(kw)
    return r


def test_objective_parts():
    assert O.run_cost(_row(), 1.0)['total'] == pytest.approx(5.0)
    assert O.run_cost(_row(prmse_cm=5e5), 1.0)['prmse'] == O.PRMSE_CAP_CM
    box = O.run_cost(_row(**{'bound_violations_applied.any_steps': 50}), 1.0)
    assert box['box'] == pytest.approx(O.P_BOX / 2)
    late = O.run_cost(_row(status='diverged', diverged_at_s=0.9), 1.0)['total']
    early = O.run_cost(_row(status='diverged', diverged_at_s=0.1), 1.0)['total']
    fault = O.run_cost(_row(status='fault'), 1.0)['total']
    assert O.P_DIVERGED < late < early < fault
    eff = O.run_cost(_row(**{'cee.T': 1.0}), 1.0)['effort']
    assert eff > 0
    # each scenario weighs the same, whatever its number of seeds
    j, per = O.objective([_row(scenario='a', prmse_cm=1.0), _row(scenario='a', prmse_cm=3.0),
                          _row(scenario='b', prmse_cm=10.0)], {'a': 1.0, 'b': 1.0})
    assert per == {'a': 2.0, 'b': 10.0} and j == pytest.approx(6.0)


def test_render_uses_hand_values_for_untuned_modes_and_states_provenance():
    rec = {'mode': 'dsmc', 'trials': 3, 'batch': 2, 'sampler': {'seed': 7}, 'training': [
        {'scenario': 'table3_line', 'duration_s': 1.0, 'seeds': [1000]}], 'versions': {'optuna': '5.1.0'},
        'code_revision': 'abc', 'best_objective': 1.5, 'best_trial': 2, 'objective_of': {'hand': 2.0},
        'wall_s': 1.0, 'gains': dict(gain_set('hand', 'dsmc'), eta=0.07, **{'lambda': [5.0, 5.0, 3, 15, 15, 3]}),
        'history': []}
    text = render({'dsmc': rec})
    data = yaml.safe_load(text)['/**']['ros__parameters']
    # searched values from the record; the rest (eta is not searched) from the hand set as it is now
    assert data['dsmc']['lambda'][:2] == [5.0, 5.0] and data['dsmc']['eta'] == gain_set('hand', 'dsmc')['eta']
    assert data['psmc'] == file_gains(gain_set('hand', 'psmc')) and 'fallback_dsmc' not in data['psmc']
    head = '\n'.join(header_lines({'dsmc': rec}))
    for s in ('3 trials', 'TPE seed 7', 'best objective 1.5', 'optuna 5.1.0', 'code abc', 'seeds 1000',
              'psmc: not tuned'):
        assert s in head


def _tune(tmp: Path, name: str, seed: int, workers: int) -> dict:
    cfg = tmp / f'config-{name}'
    cfg.mkdir()
    out = tmp / name
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.tune', 'dsmc', '--trials', '4', '--batch', '2',
                        '--seed', str(seed), '--quick', '0.3', '--workers', str(workers), '--out', str(out),
                        '--write', '--config', str(cfg)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    text = (cfg / 'tuned.yaml').read_text()
    body = text[text.index('/**:'):]
    return {'trials': json.loads((out / 'trials.json').read_text()), 'body': body,
            'record': json.loads((cfg / 'tuning' / 'dsmc.json').read_text())}


@pytest.mark.timeout(600)
def test_same_seed_and_budget_give_the_same_set(tmp_path):
    a = _tune(tmp_path, 'a', 3, 1)
    b = _tune(tmp_path, 'b', 3, 2)
    c = _tune(tmp_path, 'c', 4, 1)
    assert [t['params'] for t in a['trials']] == [t['params'] for t in b['trials']]
    assert [t['value'] for t in a['trials']] == [t['value'] for t in b['trials']]
    assert a['body'] == b['body']
    assert [t['source'] for t in a['trials']][:2] == ['hand', 'paper']
    assert [t['params'] for t in a['trials']][2:] != [t['params'] for t in c['trials']][2:]
    assert math.isfinite(a['record']['best_objective'])
    assert a['record']['best_objective'] == min(t['value'] for t in a['trials'])

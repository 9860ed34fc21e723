"""Tuning: search spaces hold the paper's Table 2 and the hand set, the objective's parts (the
bound term on the command before clipping), the training set's coverage, the budget rule, how
`tuned` is chosen, and the stored studies (same seed and budget -> same trials and set; a killed
`tune` resumes with no trial lost or run twice)."""
import itertools
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import numpy as np

from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.metrics import INPUTS, bound_violations, flatten, tracking_metrics
from quad_psmc.controllers import MODES
from quad_psmc.controllers.search import MPC_STRUCTURE, Choice, Range, apply_values, outside, values_of
from quad_psmc.core.model import QuadParams
from quad_psmc.io.config import EFFORT_WEIGHT_SETS, GAIN_SETS, ConfigError, TUNING_SEEDS, gain_set, load_params_file
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.compute import step_cpu_ms
from quad_psmc.tuning.output import (choose_tuned, convergence, file_gains, gain_set_texts, on_bound, render,
                                    tuned_choice)
from quad_psmc.tuning.study import (COMPUTE_CAP_MS, P_OVER_CAP, PROTOCOL, capped, check_space, has_structure,
                                    search_space, structure_key, trial_gains)
from quad_psmc.tuning.training import (EVALUATION_SEEDS, HAND_EVALUATION_SEEDS, TRAINING, TRAINING_SEEDS,
                                       VALIDATION_SEEDS, coverage, coverage_markdown, phases)

ROOT = Path(__file__).resolve().parents[1]
P = QuadParams()


@pytest.mark.parametrize('mode', list(MODES))
def test_space_holds_paper_and_hand_values(mode):
    assert check_space(mode) == []
    space = search_space(mode)
    assert space and all(isinstance(r, (Range, Choice)) for r in space.values())
    # the MPCs search their structure; the paper's is a point of it (flown as itself)
    assert has_structure(space) == (mode in ('nmpc', 'psmc'))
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
    assert not used & set(VALIDATION_SEEDS) and not used & set(HAND_EVALUATION_SEEDS)
    assert not set(VALIDATION_SEEDS) & (set(EVALUATION_SEEDS) | set(HAND_EVALUATION_SEEDS))
    assert not set(HAND_EVALUATION_SEEDS) & {1, 2} and len(HAND_EVALUATION_SEEDS) == 20
    assert [t.name for t in TRAINING] == ['case1_figure8', 'case2_square_wind', 'case3_helix_mismatch',
                                          'table3_line', 'table3_line_wind']


def test_hand_is_a_registered_gain_set_equal_to_the_pre_tuning_values():
    assert 'hand' in GAIN_SETS
    hand = load_params_file(ROOT / 'config' / 'controllers' / 'hand.yaml')
    assert hand['dsmc.lambda'] == [2.0, 2.0, 3.0, 15.0, 15.0, 3.0]
    assert hand['psmc.Ws'] == [10.0, 10.0, 10.0, 0.1, 0.1, 1.0]


def _row(**kw):
    r = {'scenario': 's', 'status': 'finished', 'prmse_cm': 5.0, 'steps': 100,
         **{f'cee.{u}': 0.0 for u in INPUTS},
         **{f'bound_violations_cmd.{k}.{u}': 0.0 for k in ('share', 'mean_excess') for u in INPUTS}}
    r.update(kw)
    return r


def test_objective_parts():
    assert O.run_cost(_row(), 1.0)['total'] == pytest.approx(5.0)
    assert O.run_cost(_row(prmse_cm=5e5), 1.0)['prmse'] == O.PRMSE_CAP_CM
    late = O.run_cost(_row(status='diverged', diverged_at_s=0.9), 1.0)['total']
    early = O.run_cost(_row(status='diverged', diverged_at_s=0.1), 1.0)['total']
    fault = O.run_cost(_row(status='fault'), 1.0)['total']
    assert O.P_DIVERGED < late < early < fault
    eff = O.run_cost(_row(**{'cee.T': 1.0}), 1.0)['effort']
    assert eff > 0
    assert O.run_cost(_row(**{'cee.T': 1.0}), 1.0, w_effort=30.0)['effort'] == pytest.approx(3 * eff)
    assert O.run_cost(_row(**{'cee.T': 1.0}), 1.0, w_effort=0.0)['effort'] == 0.0
    # each scenario weighs the same, whatever its number of seeds
    j, per = O.objective([_row(scenario='a', prmse_cm=1.0), _row(scenario='a', prmse_cm=3.0),
                          _row(scenario='b', prmse_cm=10.0)], {'a': 1.0, 'b': 1.0})
    assert per == {'a': 2.0, 'b': 10.0} and j == pytest.approx(6.0)
    # a row that says nothing of the command against eq. 28 counts as outside everywhere
    bare = {k: v for k, v in _row().items() if not k.startswith('bound_')}
    assert O.bound_term(bare) == pytest.approx(O.P_BOUND * 8)


def _run_row(u_cmd, u_raw=None):
    """A campaign row of a synthetic run, through the analyser's metrics and flattening."""
    n = len(u_cmd)
    z = np.zeros((n, 3))
    m = tracking_metrics(z, z, z, z, u_cmd, u_applied=np.clip(u_cmd, P.u_min, P.u_max))
    if u_raw is not None:
        m['bound_violations_raw'] = bound_violations(u_raw, P)
    return {'scenario': 's', 'status': 'finished', **flatten(m)}


def test_bound_term_sees_the_command_before_clipping():
    n = 200
    inside = np.tile(np.asarray(P.u_min) + 0.5 * (np.asarray(P.u_max) - np.asarray(P.u_min)), (n, 1))
    row = _run_row(inside)
    assert O.bound_term(row) == 0.0 and O.run_cost(row, 2.0)['bound'] == 0.0
    # T above its bound by 2 N on the last half of the steps, tau_x below by 0.1 N m on a quarter
    out = inside.copy()
    out[n // 2:, 0] = P.u_max[0] + 2.0
    out[:n // 4, 1] = P.u_min[1] - 0.1
    row = _run_row(out)
    span = np.asarray(P.u_max) - np.asarray(P.u_min)
    parts = O.bound_parts(row)
    assert parts['section'] == 'bound_violations_cmd'
    assert parts['T'] == pytest.approx((0.5, 1.0 / span[0]))
    assert parts['tau_x'] == pytest.approx((0.25, 0.025 / span[1]))
    assert parts['tau_y'] == (0.0, 0.0) and parts['tau_z'] == (0.0, 0.0)
    assert O.bound_term(row) == pytest.approx(O.P_BOUND * (0.5 + 1.0 / span[0] + 0.25 + 0.025 / span[1]))
    # the applied input is clipped into eq. 28: the old term on it is 0 on the same run
    assert row['bound_violations_applied.any_steps'] == 0
    # an MPC: its published command is clipped, its own first input (u_raw) is what the term reads
    mpc = _run_row(np.clip(out, P.u_min, P.u_max), u_raw=out)
    assert O.bound_parts(mpc)['section'] == 'bound_violations_raw'
    assert O.bound_term(mpc) == pytest.approx(O.bound_term(row))
    assert O.bound_term(_run_row(np.clip(out, P.u_min, P.u_max))) == 0.0


def test_case3_training_covers_both_signs_of_the_mass_variation_and_a_10s_disturbance():
    rows = {r['scenario']: r for r in coverage()}
    c3 = rows['case3_helix_mismatch']
    assert c3['training']['lighter'] > 3.0 and c3['training']['heavier'] > 3.0
    assert c3['training']['input disturbance'] >= 10.0
    # the window starts, as the evaluation does, with the step to the lighter vehicle
    assert c3['full']['mass step'] == pytest.approx(40 * math.sin(5.0))
    assert c3['training']['mass step'] < -30
    # the window before this one ([2, 6] s) only ever made the vehicle heavier
    old = phases({'uncertainty': {'mass_window': [2.0, 6.0], 'du_window': [7.0, 10.0]}}, 11.0)
    assert old['lighter'] == 0.0 and old['heavier'] > 3.0 and old['input disturbance'] == 3.0
    text = coverage_markdown()
    assert '| | lighter | 6.95 s | 4.45 s |' in text and 'not covered' not in text.split('case3')[1].split('table3')[0]


def test_convergence_rule_and_bounds():
    flat = [100.0] * 3 + [50.0] + [49.5] * 12            # 16 trials: best 49.5 from trial 4 on
    c = convergence(flat, min_trials=16)
    assert c['best_at_3q'] == 49.5 and c['improvement'] == 0.0 and c['converged'] and c['judged']
    # too short to judge by default: unchanged for a quarter of 16 trials says nothing yet
    assert not convergence(flat)['converged'] and not convergence(flat)['judged']
    late = [100.0] * 12 + [90.0, 80.0, 80.0, 80.0]         # 20 % better in the last quarter
    c = convergence(late, min_trials=16)
    assert c['improvement'] == pytest.approx(0.2) and not c['converged']
    # 1.5 % over the last quarter of 100 trials is converged, 2.5 % is not
    assert convergence([100.0] * 75 + [98.5] * 25)['converged']
    assert not convergence([100.0] * 75 + [97.5] * 25)['converged']
    assert not convergence([1.0, 2.0])['converged']
    space = {'a': Range('a', None, 0.01, 100.0), 'b': Range('b', None, 0.0, 1.0, log=False)}
    assert on_bound({'a': 0.0105, 'b': 0.5}, space) == ['a 0.0105 at low bound 0.01']
    assert on_bound({'a': 1.0, 'b': 0.99}, space) == ['b 0.99 at high bound 1']
    assert on_bound({'a': 1.0, 'b': 0.5}, space) == []


def _rec(mode, seed, best, **kw):
    return {'protocol': PROTOCOL, 'name': f'{mode}-s{seed}', 'mode': mode, 'seed': seed, 'leave_out': None,
            'w_effort': O.W_EFFORT, 'trials': 3, 'batch': 2, 'sampler': {'seed': seed}, 'training': [
                {'scenario': 'table3_line', 'duration_s': 1.0, 'seeds': [1000]}], 'versions': {'optuna': '5.1.0'},
            'code_revision': 'abc', 'best_objective': best, 'best_trial': 2, 'objective_of': {'hand': 2.0},
            'wall_s': 1.0, 'convergence': {'converged': False, 'improvement': 0.05}, 'history': [],
            'gains': dict(gain_set('hand', mode), eta=0.07, **{'lambda': [5.0 + seed, 5.0 + seed, 3, 15, 15, 3]}),
            **kw}


def test_tuned_is_the_best_seed_on_validation_else_on_training():
    recs = {f'dsmc-s{s}': _rec('dsmc', s, b) for s, b in ((0, 3.0), (1, 1.0), (2, 2.0))}
    recs['dsmc-w0-s0'] = _rec('dsmc', 0, 0.1, name='dsmc-w0-s0', w_effort=0.0)    # not a main study
    r, why = choose_tuned(recs, {})['dsmc']
    assert r['seed'] == 1 and 'TRAINING' in why
    val = {'dsmc': {'by_seed': {'0': {'value': 9.0}, '1': {'value': 8.0}, '2': {'value': 4.0}}}}
    r, why = choose_tuned(recs, val)['dsmc']
    assert r['seed'] == 2 and 'validation objective 4' in why
    text = render(choose_tuned(recs, val), 'tuned')
    data = yaml.safe_load(text)['/**']['ros__parameters']
    # searched values from the record; the rest (eta is not searched) from the hand set as it is now
    assert data['dsmc']['lambda'][:2] == [7.0, 7.0] and data['dsmc']['eta'] == gain_set('hand', 'dsmc')['eta']
    assert data['psmc'] == file_gains(gain_set('hand', 'psmc')) and 'fallback_dsmc' not in data['psmc']
    head = text[:text.index('/**:')]
    for s in ('3 trials', 'TPE seed 2', 'best objective 2', 'optuna 5.1.0', 'code abc', 'seeds 1000',
              'psmc: not tuned', 'NOT converged: the best improved by 5.0 %', 'chosen: seed 2'):
        assert s in head


def test_tuned_seed_sets_are_registered_gain_sets():
    assert [f'tuned-s{s}' for s in TUNING_SEEDS] == [g for g in GAIN_SETS if g.startswith('tuned-s')]
    assert len(TUNING_SEEDS) >= 5
    for s in TUNING_SEEDS:
        assert (ROOT / 'config' / 'controllers' / f'tuned-s{s}.yaml').is_file()
        assert set(gain_set(f'tuned-s{s}', 'dsmc')) == set(gain_set('hand', 'dsmc'))


def test_a_missing_effort_weight_set_says_how_to_make_it(tmp_path, monkeypatch):
    monkeypatch.setenv('QUAD_PSMC_CONFIG_DIR', str(tmp_path))
    with pytest.raises(ConfigError, match=r"gain set 'tuned-w30' is not generated yet: run `tune MODE --seed 0 "
                                          r"--effort-weight 30` for every mode"):
        gain_set('tuned-w30', 'dsmc')


def test_effort_weight_sets_are_written_once_every_mode_has_its_study(tmp_path):
    assert sorted(EFFORT_WEIGHT_SETS) == [w for w in O.EFFORT_WEIGHTS if w != O.W_EFFORT]
    assert set(EFFORT_WEIGHT_SETS.values()) <= set(GAIN_SETS)
    modes = list(MODES)

    def rec(mode, seed, best, **kw):
        return _rec(mode, seed, best, gains=file_gains(gain_set('hand', mode)), **kw)

    for mode in modes:
        (tmp_path / f'{mode}-s0.json').write_text(json.dumps(rec(mode, 0, 5.0)))
    for mode in modes[:-1]:
        (tmp_path / f'{mode}-w0-s0.json').write_text(json.dumps(rec(mode, 0, 1.0, name=f'{mode}-w0-s0',
                                                                         w_effort=0.0)))
    # a seed-1 study at weight 0 is not the sensitivity study (seed 0) and fills no gap
    (tmp_path / f'{modes[-1]}-w0-s1.json').write_text(json.dumps(rec(modes[-1], 1, 1.0, name=f'{modes[-1]}-w0-s1',
                                                                        w_effort=0.0)))
    assert 'tuned-w0.yaml' not in gain_set_texts(tmp_path)
    (tmp_path / f'{modes[-1]}-w0-s0.json').write_text(json.dumps(rec(modes[-1], 0, 1.0, name=f'{modes[-1]}-w0-s0',
                                                                        w_effort=0.0)))
    texts = gain_set_texts(tmp_path)
    assert 'tuned-w30.yaml' not in texts
    head = texts['tuned-w0.yaml'].split('/**:')[0]
    assert '+ 0 x effort' in head and '+ 10 x effort' not in head
    assert all(f'# {m}: {m}-w0-s0: 3 trials' in head for m in modes)
    assert '+ 10 x effort' in texts['tuned-s0.yaml'] and '-w0-' not in texts['tuned-s0.yaml']
    assert 'budget unlike' not in head
    (tmp_path / 'ibc-w0-s0.json').write_text(json.dumps(rec('ibc', 0, 1.0, name='ibc-w0-s0', w_effort=0.0,
                                                            trials=5)))
    head = gain_set_texts(tmp_path)['tuned-w0.yaml'].split('/**:')[0]
    assert "chosen: a budget unlike the weight-10 study's (3 trials)" in head and head.count('budget unlike') == 1


def _tune(cfg: Path, seed: int, workers: int, trials: int = 6, start_new_session: bool = False):
    cmd = [sys.executable, '-m', 'quad_psmc.cli.tune', 'dsmc', '--trials', str(trials), '--batch', '2', '--seed',
           str(seed), '--quick', '1.0', '--workers', str(workers), '--out', str(cfg / 'out'), '--config', str(cfg)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=start_new_session)


def _states(db: Path) -> dict:
    if not db.is_file():
        return {}
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return dict(c.execute('select state, count(*) from trials group by state').fetchall())
    except sqlite3.OperationalError:
        return {}


def _finish(p, cfg: Path, seed: int) -> dict:
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    return json.loads((cfg / 'tuning' / f'dsmc-s{seed}.json').read_text())


@pytest.mark.timeout(600)
def test_same_seed_and_budget_give_the_same_set_and_a_killed_tune_resumes(tmp_path):
    cfg = {k: tmp_path / f'cfg-{k}' for k in 'abc'}
    a = _finish(_tune(cfg['a'], 3, 1), cfg['a'], 3)
    # b: the same study on two workers, killed with -9 (with its Dask workers) while a batch is in flight
    p = _tune(cfg['b'], 3, 2, start_new_session=True)
    db = cfg['b'] / 'tuning' / 'dsmc-s3.sqlite3'
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (_states(db).get('COMPLETE', 0) >= 2 and _states(db).get('RUNNING')
                                               and (cfg['b'] / 'out' / 'batches' / 'batch_0002').is_dir()):
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    left = _states(db)
    assert left.get('RUNNING', 0) >= 1 and 2 <= left.get('COMPLETE', 0) < 6, left
    b = _finish(_tune(cfg['b'], 3, 2), cfg['b'], 3)
    c = _finish(_tune(cfg['c'], 4, 1), cfg['c'], 4)
    assert a['trials'] == b['trials'] == 6 and [h[0] for h in b['history']] == list(range(6))
    assert a['history'] == b['history'] and a['gains'] == b['gains']
    assert [h[2] for h in a['history']][:2] == ['hand', 'paper']
    assert [h[1] for h in a['history']][2:] != [h[1] for h in c['history']][2:]
    assert math.isfinite(a['best_objective']) and a['best_objective'] == min(h[1] for h in a['history'])
    assert len(b['sessions']) == 2 and b['sessions'][0]['interrupted'] is None
    assert b['sessions'][1]['interrupted'] is False and b['code_revision'] and b['versions']['optuna']
    assert b['objective'] == O.objective_text() and b['training'][0]['scenario'] == 'table3_line'
    # the gain set of seed 3 is generated from the storage, the other seeds' are the hand set
    text = (cfg['a'] / 'tuned-s3.yaml').read_text()
    body = text[text.index('/**:'):]
    assert (cfg['b'] / 'tuned-s3.yaml').read_text().endswith(body) and '# dsmc: dsmc-s3: 6 trials' in text
    tuned = yaml.safe_load(body)['/**']['ros__parameters']['dsmc']
    assert tuned['lambda'][:2] == [a['gains']['lambda'][0]] * 2
    # another budget extends the same study; another batch size is refused with one line
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.tune', 'dsmc', '--trials', '6', '--batch', '3',
                        '--seed', '3', '--quick', '1.0', '--config', str(cfg['a'])], capture_output=True, text=True)
    assert r.returncode == 2 and 'other settings (batch)' in r.stderr and len(r.stderr.splitlines()) == 1
    # the validation step flies every seed's best set (here the one seed) and makes it `tuned`
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.tune', 'dsmc', '--validate', '--quick', '1.0',
                        '--workers', '1', '--config', str(cfg['a']), '--out', str(cfg['a'] / 'val')],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    val = json.loads((cfg['a'] / 'tuning' / 'validation' / 'dsmc.json').read_text())
    assert list(val['by_seed']) == ['3'] and math.isfinite(val['by_seed']['3']['value'])
    tuned = (cfg['a'] / 'tuned.yaml').read_text()
    assert tuned.endswith(body) and 'chosen: seed 3: lowest validation objective' in tuned
    tables = (cfg['a'] / 'tuning' / 'TABLES.md').read_text()
    assert f"| dsmc-s3 | 6 | {fmt_sig(a['best_objective'], 4, strip=True)} ({a['best_trial']}) |" in tables
    assert '| dsmc | 3 | 6 |' in tables and tables.split('| dsmc | 3 | 6 |')[1].split('\n')[0].endswith('| yes |')


def test_compute_cap_makes_a_slow_structure_inadmissible():
    hand, paper = gain_set('hand', 'nmpc'), gain_set('paper', 'nmpc')
    assert structure_key(hand) == 'rti-h50ms-N15-rk4' and structure_key(paper) == 'fatrop-h10ms-N15-rk4'
    assert structure_key(gain_set('hand', 'dsmc')) is None
    seen = {}
    assert capped(40.0, 'rti-h50ms-N15-rk4', 1.2, seen, 5.0) == 40.0
    assert capped(30.0, 'fatrop-h10ms-N15-rk4', 7.5, seen, 5.0) == P_OVER_CAP > 2 * O.P_DIVERGED
    # a structure is measured once: a later, faster-looking trial of it is still over the cap
    assert capped(20.0, 'fatrop-h10ms-N15-rk4', 3.0, seen, 5.0) == P_OVER_CAP
    assert seen == {'rti-h50ms-N15-rk4': 1.2, 'fatrop-h10ms-N15-rk4': 7.5}
    assert capped(20.0, 'rti-h20ms-N10-euler', math.nan, seen, 5.0) == P_OVER_CAP     # nothing measured
    assert capped(20.0, None, math.nan, seen, 5.0) == 20.0                              # not an MPC
    # the enqueued sets fly as themselves: the paper's MPC with its own structure
    assert trial_gains('psmc', {}, 'paper') == file_gains(gain_set('paper', 'psmc'))
    assert len(list(itertools.product(*(r.options for r in MPC_STRUCTURE.values())))) == 36


def test_step_cpu_time_ranks_laws_whatever_the_load():
    # CPU time per call (not wall time): the MPC's RTI step (about 0.2 ms with the native QP)
    # costs about twice DSMC's closed form (about 0.09 ms), and the ranking survives a loaded machine
    dsmc = step_cpu_ms('dsmc', file_gains(gain_set('hand', 'dsmc')), seconds=1.0)
    nmpc = step_cpu_ms('nmpc', file_gains(gain_set('hand', 'nmpc')), seconds=1.0)
    assert 0 < dsmc < COMPUTE_CAP_MS and nmpc > 1.3 * dsmc


def test_tuned_keeps_the_older_record_until_every_study_is_converged_and_validated(tmp_path):
    (tmp_path / 'legacy').mkdir()
    (tmp_path / 'validation').mkdir()
    old = dict(_rec('dsmc', 0, 50.0), name='dsmc', protocol=None)
    (tmp_path / 'legacy' / 'dsmc.json').write_text(json.dumps(old))
    for s, best in ((0, 3.0), (1, 2.0)):
        (tmp_path / f'dsmc-s{s}.json').write_text(json.dumps(_rec('dsmc', s, best)))
    assert tuned_choice(tmp_path)['dsmc'][0]['name'] == 'dsmc'               # not validated
    (tmp_path / 'validation' / 'dsmc.json').write_text(json.dumps(
        {'by_seed': {'0': {'value': 1.0}, '1': {'value': 4.0}}}))
    assert tuned_choice(tmp_path)['dsmc'][0]['name'] == 'dsmc'               # validated, not converged
    for s, best in ((0, 3.0), (1, 2.0)):
        (tmp_path / f'dsmc-s{s}.json').write_text(json.dumps(_rec('dsmc', s, best, convergence={'converged': True})))
    r, why = tuned_choice(tmp_path)['dsmc']
    assert r['name'] == 'dsmc-s0' and 'validation objective 1' in why    # seed 0: best on validation

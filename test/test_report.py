"""The paper's claims as a pure function of metrics (both outcomes of every claim), Table 3 beside
the paper's numbers, scenario copies for --quick and saturation, and the report built from bags."""
import copy
import io
import json
import subprocess
import sys

import pytest
import yaml

from bagtools import pose, status, vec3, wrench, write_bag
from quad_psmc.io import topics as T
from quad_psmc.analysis.report import (PAPER_TABLE3, build, claim_sentences, derived_scenario, evaluate_claims,
                                       table3_disagreements, table3_markdown, watch, write_derived_scenario)
from quad_psmc.io.scenario import load_scenario

SPAN = [9.3585, 1.1698, 1.1698, 0.1014]


def bv(over=()):
    """bound_violations with the inputs in ``over`` exceeded (10 steps, by 0.2 N m)."""
    return {'count': [10 if j in over else 0 for j in range(4)], 'share': [0.1 if j in over else 0 for j in range(4)],
            'worst_excess': [0.2 if j in over else 0.0 for j in range(4)], 'any_steps': 10 if over else 0}


def run(scen, ctrl, gain='tuned', **kw):
    m = {'scenario': scen, 'mode': 'dsmc' if ctrl.startswith('dsmc') else ctrl, 'gain_set': gain,
         'saturate': ctrl == 'dsmc-sat', 'steps': 1000, 'run_status': 'finished', 'prmse_cm': 1.0, 'armse_deg': 0.5,
         'max_position_error_m': 0.05, 'settle_time_s': 0.0, 'cse': [1.0, 1.0, 1.0, 1.0], 'cee': [1.0, 1.0, 1.0, 1.0],
         'bound_violations_cmd': bv(), 'compute_time_ms': {'mean': 0.5, 'p50': 0.5, 'p99': 1.0, 'max': 2.0},
         'phases': {'wind': {'max_position_error_m': 0.05, 'cee': [1.0] * 4, 'bound_violations_cmd': bv()},
                    'mass_variation': {'max_position_error_m': 0.05, 'bound_violations_cmd': bv()},
                    'input_disturbance': {'max_position_error_m': 0.05, 'bound_violations_cmd': bv()}}}
    for k, v in kw.items():
        if isinstance(v, dict) and isinstance(m.get(k), dict):
            for k2, v2 in v.items():
                if isinstance(v2, dict) and isinstance(m[k].get(k2), dict):
                    m[k][k2].update(v2)
                else:
                    m[k][k2] = v2
        else:
            m[k] = v
    return m


def paper_world(gain='tuned'):
    """Metrics of a world where everything the paper says is true."""
    nm_cee = [0.1] * 4
    runs = [
        run('case1_figure8', 'dsmc', gain, bound_violations_cmd=bv(over=(2, 3)), settle_time_s=2.0),
        run('case1_figure8', 'psmc', gain, settle_time_s=3.0),
        run('case1_figure8', 'nmpc', gain, settle_time_s=6.0, cee=nm_cee, compute_time_ms={'mean': 10.0}),
        run('case2_square_wind', 'dsmc', gain, max_position_error_m=0.1,
            phases={'wind': {'max_position_error_m': 0.1, 'cee': [2.0] * 4, 'bound_violations_cmd': bv(over=(1, 2))}}),
        run('case2_square_wind', 'dsmc-sat', gain, max_position_error_m=0.5, phases={'wind': {
            'max_position_error_m': 0.5}}),
        run('case2_square_wind', 'psmc', gain, phases={'wind': {'max_position_error_m': 0.12, 'cee': [1.0] * 4}}),
        run('case2_square_wind', 'nmpc', gain, cee=nm_cee, max_position_error_m=0.42, phases={'wind': {
            'max_position_error_m': 0.42, 'position_error_max_axis_m': [0.4, 0.3, 0.05]}}),
        run('case3_helix_mismatch', 'dsmc', gain, prmse_cm=10.0,
            phases={'mass_variation': {'bound_violations_cmd': bv(over=(0, 3))}}),
        run('case3_helix_mismatch', 'psmc', gain, prmse_cm=2.0),
        run('case3_helix_mismatch', 'nmpc', gain, prmse_cm=20.0, cee=nm_cee),
        run('table3_line', 'dsmc', gain, prmse_cm=0.015, armse_deg=0.046),
        run('table3_line', 'psmc', gain, prmse_cm=0.02, armse_deg=0.03),
        run('table3_line', 'nmpc', gain, prmse_cm=0.058, armse_deg=0.005, cee=nm_cee, compute_time_ms={'mean': 16.0}),
        run('table3_line_wind', 'dsmc', gain, prmse_cm=0.15, armse_deg=0.49),
        run('table3_line_wind', 'psmc', gain, prmse_cm=0.2, armse_deg=0.3),
        run('table3_line_wind', 'nmpc', gain, prmse_cm=4.7, armse_deg=1.6, cee=nm_cee, compute_time_ms={'mean': 26.7}),
    ]
    return runs


def verdicts(runs, gain='tuned'):
    return {c['id']: c['verdict'] for c in evaluate_claims(runs, gain, span=SPAN)}


CLAIM_IDS = ['dsmc_torque_limits_case1', 'all_track_case1', 'nmpc_wind_deviation_case2', 'dsmc_psmc_track_wind_case2',
             'psmc_within_bounds', 'dsmc_sat_deviates_wind_case2', 'dsmc_limits_mismatch_case3', 'nmpc_lowest_cee',
             'psmc_best_mismatch_case3', 'table3_nominal_small_errors', 'table3_wind_smc_better', 'nmpc_slowest',
             'faster_response_case1', 'psmc_less_chattering_case2', 'dsmc_limits_wind_case2']


def test_every_claim_holds_in_the_papers_world():
    v = verdicts(paper_world())
    assert list(v) == CLAIM_IDS
    assert set(v.values()) == {'holds'}, {k: x for k, x in v.items() if x != 'holds'}


def _set(runs, scen, ctrl, **kw):
    for i, m in enumerate(runs):
        if m['scenario'] == scen and (m['mode'] + ('-sat' if m['saturate'] else '')) == ctrl:
            runs[i] = run(scen, ctrl, m['gain_set'], **{**{k: copy.deepcopy(m[k]) for k in m if k not in (
                'scenario', 'mode', 'gain_set', 'saturate')}, **kw})
            return runs
    raise KeyError((scen, ctrl))


# one change per claim that makes it false
BREAKS = {
    'dsmc_torque_limits_case1': lambda r: _set(r, 'case1_figure8', 'dsmc', bound_violations_cmd=bv(over=(2,))),
    'all_track_case1': lambda r: _set(r, 'case1_figure8', 'nmpc', settle_time_s=None),
    'nmpc_wind_deviation_case2': lambda r: _set(r, 'case2_square_wind', 'nmpc', phases={'wind': {
        'max_position_error_m': 0.05}}),
    'dsmc_psmc_track_wind_case2': lambda r: _set(r, 'case2_square_wind', 'psmc', phases={'wind': {
        'max_position_error_m': 0.3}}),
    'psmc_within_bounds': lambda r: _set(r, 'case3_helix_mismatch', 'psmc', bound_violations_cmd=bv(over=(1,))),
    'dsmc_sat_deviates_wind_case2': lambda r: _set(r, 'case2_square_wind', 'dsmc-sat', max_position_error_m=0.11),
    'dsmc_limits_mismatch_case3': lambda r: _set(r, 'case3_helix_mismatch', 'dsmc', phases={'mass_variation': {
        'bound_violations_cmd': bv()}, 'input_disturbance': {'bound_violations_cmd': bv(over=(1,))}}),
    'nmpc_lowest_cee': lambda r: _set(r, 'table3_line', 'psmc', cee=[1.0, 0.05, 1.0, 1.0]),
    'psmc_best_mismatch_case3': lambda r: _set(r, 'case3_helix_mismatch', 'psmc', prmse_cm=12.0),
    'table3_nominal_small_errors': lambda r: _set(r, 'table3_line', 'psmc', armse_deg=0.1),
    'table3_wind_smc_better': lambda r: _set(r, 'table3_line_wind', 'dsmc', prmse_cm=5.0),
    'nmpc_slowest': lambda r: _set(r, 'table3_line_wind', 'dsmc', compute_time_ms={'mean': 30.0}),
    'faster_response_case1': lambda r: _set(r, 'case1_figure8', 'psmc', settle_time_s=7.0),
    'psmc_less_chattering_case2': lambda r: _set(r, 'case2_square_wind', 'psmc', phases={'wind': {
        'cee': [1.0, 1.0, 3.0, 1.0]}}),
    'dsmc_limits_wind_case2': lambda r: _set(r, 'case2_square_wind', 'dsmc', phases={'wind': {
        'bound_violations_cmd': bv(over=(0, 3))}}),
}


@pytest.mark.parametrize('claim', CLAIM_IDS)
def test_each_claim_can_fail(claim):
    v = verdicts(BREAKS[claim](paper_world()))
    assert v[claim] == 'does not hold'
    # only that claim (and those that share its numbers) changed
    changed = {k for k, x in v.items() if x != 'holds'}
    assert claim in changed and len(changed) <= 3, changed


def test_claim_evidence_carries_the_numbers():
    cl = {c['id']: c for c in evaluate_claims(paper_world(), 'tuned', span=SPAN)}
    assert '0.42 m' in cl['nmpc_wind_deviation_case2']['evidence'] and 'x 0.4 m' in cl[
        'nmpc_wind_deviation_case2']['evidence']
    assert 'tau_y: 10 steps over' in cl['dsmc_torque_limits_case1']['evidence']
    assert cl['dsmc_torque_limits_case1']['figures'] == ['figures/case1_figure8-tuned-inputs.png']
    assert 'lowest in 20 of 20' in cl['nmpc_lowest_cee']['evidence']


def test_missing_runs_are_not_tested_and_gain_sets_do_not_mix():
    assert set(verdicts([]).values()) == {'not tested'}
    assert set(verdicts(paper_world('paper'), 'tuned').values()) == {'not tested'}
    assert set(verdicts(paper_world('paper'), 'paper').values()) == {'holds'}
    # a claim over several controllers is decided on those that ran, and says which did not
    only_dsmc = [m for m in paper_world() if m['mode'] == 'dsmc']
    cl = {c['id']: c for c in evaluate_claims(only_dsmc, 'tuned', span=SPAN)}
    assert cl['all_track_case1']['verdict'] == 'holds'
    assert 'nmpc not run' in cl['all_track_case1']['evidence'] and 'psmc not run' in cl['all_track_case1']['evidence']
    assert cl['nmpc_lowest_cee']['verdict'] == 'not tested'
    # a failed run (no bag) is named
    failed = only_dsmc + [{'scenario': 'case1_figure8', 'mode': 'nmpc', 'gain_set': 'tuned', 'error': 'plant crashed'}]
    ev = {c['id']: c for c in evaluate_claims(failed, 'tuned', span=SPAN)}['all_track_case1']['evidence']
    assert 'nmpc run failed (plant crashed)' in ev


def test_diverged_runs():
    w = _set(paper_world(), 'case1_figure8', 'dsmc', max_position_error_m=300.0, run_status='finished')
    cl = {c['id']: c for c in evaluate_claims(w, 'tuned', span=SPAN)}
    assert cl['all_track_case1']['verdict'] == 'does not hold'       # diverged: does not track
    assert cl['dsmc_torque_limits_case1']['verdict'] == 'holds'
    assert 'Trivially' in cl['dsmc_torque_limits_case1']['evidence']
    # saturated DSMC "deviates" only means something when the unsaturated one tracks
    w = _set(paper_world(), 'case2_square_wind', 'dsmc', max_position_error_m=900.0)
    w = _set(w, 'case2_square_wind', 'dsmc-sat', max_position_error_m=200.0)
    cl = {c['id']: c for c in evaluate_claims(w, 'tuned', span=SPAN)}
    assert cl['dsmc_sat_deviates_wind_case2']['verdict'] == 'does not hold'
    assert 'diverges too' in cl['dsmc_sat_deviates_wind_case2']['evidence']


def test_bounds_tolerance():
    """An excess below 0.1 % of the input's range (a solver's tolerance) is not a violation."""
    w = _set(paper_world(), 'case2_square_wind', 'psmc', bound_violations_cmd={
        'count': [0, 3, 0, 0], 'share': [0] * 4, 'worst_excess': [0.0, 1e-4, 0.0, 0.0], 'any_steps': 3})
    assert verdicts(w)['psmc_within_bounds'] == 'holds'
    w = _set(w, 'case2_square_wind', 'psmc', bound_violations_cmd={
        'count': [0, 3, 0, 0], 'share': [0] * 4, 'worst_excess': [0.0, 0.01, 0.0, 0.0], 'any_steps': 3})
    assert verdicts(w)['psmc_within_bounds'] == 'does not hold'


def test_claim_5_is_decided_on_the_raw_optimiser_input():
    """The recorded command is clipped to eq. 28 (within bounds by construction): a run whose raw
    first input leaves the box while the command does not fails the claim."""
    inside = {'count': [0] * 4, 'share': [0] * 4, 'worst_excess': [0.0] * 4, 'any_steps': 0}
    out = {'count': [0, 5, 0, 0], 'share': [0] * 4, 'worst_excess': [0.0, 0.01, 0.0, 0.0], 'any_steps': 5}
    w = paper_world()
    for s in ('case1_figure8', 'case2_square_wind', 'case3_helix_mismatch', 'table3_line', 'table3_line_wind'):
        try:
            w = _set(w, s, 'psmc', bound_violations_cmd=inside, bound_violations_raw=inside)
        except KeyError:
            pass
    cl = {c['id']: c for c in evaluate_claims(w, 'tuned', span=SPAN)}['psmc_within_bounds']
    assert cl['verdict'] == 'holds' and 'by construction' in cl['evidence'] and 'raw input' in cl['evidence']
    w = _set(w, 'case3_helix_mismatch', 'psmc', bound_violations_raw=out)
    cl = {c['id']: c for c in evaluate_claims(w, 'tuned', span=SPAN)}['psmc_within_bounds']
    assert cl['verdict'] == 'does not hold' and 'tau_x' in cl['evidence']


def test_table3_beside_the_paper():
    w = paper_world()
    text = table3_markdown(w, 'tuned')
    assert 'dsmc (paper: SMC)' in text and 'nmpc (paper: NMPC)' in text and 'IBC (paper only)' in text
    assert '| 0.015 | 0.0151 |' in text              # our DSMC PRMSE beside the paper's SMC
    assert '| 4.7 | 4.67 |' in text                  # our NMPC with wind beside the paper's
    assert 'psmc |' in text and 'psmc (paper' not in text
    assert PAPER_TABLE3['table3_line_wind']['NMPC']['time_ms'] == 26.7
    # ours vs theirs: PRMSE 0.015 vs 0.0151 agrees; CEE 1.0 vs 2.3e-4 is flagged
    d = table3_disagreements(w, 'tuned')
    assert not any('PRMSE' in x and 'table3_line,' in x and 'dsmc' in x for x in d)
    assert any('table3_line, dsmc vs paper SMC: CEE T' in x for x in d)


def test_quick_and_saturated_scenario_copies(tmp_path):
    raw = {'description': 'c2', 'duration': 50.0, 'trajectory': {'kind': 'square'},
           'wind': {'t_on': 10.0, 't_off': 30.0, 'ramp_time': 1.0},
           'uncertainty': {'mass_window': [10.0, 30.0], 'du_window': [40.0, 50.0]}}
    q = derived_scenario(raw, quick=True)
    assert q['duration'] == 15.0 and (q['wind']['t_on'], q['wind']['t_off']) == (3.0, 9.0)
    assert q['uncertainty'] == {'mass_window': [3.0, 9.0], 'du_window': [12.0, 15.0]}
    assert raw['duration'] == 50.0                     # the original is untouched
    s = derived_scenario(raw, saturate=True)
    assert s['controller'] == {'dsmc': {'saturate': True}} and s['duration'] == 50.0
    f = write_derived_scenario('case2_square_wind', tmp_path / 'sat' / 'case2_square_wind.yaml', quick=True,
                               saturate=True)
    sc = load_scenario(str(f))
    assert sc['name'] == 'case2_square_wind' and sc['duration'] == 15.0
    assert sc['controller']['dsmc']['saturate'] is True and sc['wind']['t_on'] == 3.0


def _bag_run(runs, name, scen, mode, gain, err, saturate=False):
    """A run folder with a 2 s synthetic bag (x error ``err``)."""
    d = runs / name
    d.mkdir(parents=True)
    msgs = []
    for k in range(200):
        ns = k * 10_000_000
        msgs += [(T.POSE, ns, pose(ns, (err, 0.0, 1.0), (0.0, 0.0, 0.0))),
                 (T.REF_POSE, ns, pose(ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))),
                 (T.ATT_REF, ns, vec3(ns, (0.0, 0.0, 0.0))),
                 (T.CMD, ns, wrench(ns, (4.77, 0.0, 0.0, 0.0))),
                 (T.CTRL_STATUS, ns, status(ns, {'mode': mode, 'compute_time_ms': 0.3}))]
    write_bag(d / 'bag', msgs)
    scenario = {'name': scen, 'mode': mode, 'seed': 1, 'duration': 2.0, 'wind': {'t_on': 0.5, 't_off': 1.5}}
    if saturate:
        scenario['controller'] = {'dsmc': {'saturate': True}}
    (d / 'scenario.yaml').write_text(yaml.safe_dump(scenario))
    return d


def test_build_writes_the_report_from_bags(tmp_path):
    runs = tmp_path / 'runs'
    _bag_run(runs, 'case2_square_wind-dsmc-tuned', 'case2_square_wind', 'dsmc', 'tuned', 0.05)
    _bag_run(runs, 'case2_square_wind-dsmc-sat-tuned', 'case2_square_wind', 'dsmc', 'tuned', 0.5, saturate=True)
    rows = [('case2_square_wind', 'dsmc', 'dsmc', 'tuned', 'ok', '0', '3.0', 'case2_square_wind-dsmc-tuned', ''),
            ('case2_square_wind', 'dsmc-sat', 'dsmc', 'tuned', 'ok', '0', '3.1', 'case2_square_wind-dsmc-sat-tuned',
             ''),
            ('case2_square_wind', 'nmpc', 'nmpc', 'tuned', 'failed', '1', '9.9', 'case2_square_wind-nmpc-tuned',
             'plant failed')]
    head = 'scenario\tcontroller\tmode\tgain_set\tstatus\texit_status\twall_s\trun_dir\tmessage'
    (runs / 'index.tsv').write_text('\n'.join([head] + ['\t'.join(r) for r in rows]) + '\n')
    (runs / 'notes.txt').write_text("mode 'psmc' skipped: not in this build\n")
    out = tmp_path / 'report'
    f = build(runs, out, log=lambda *a: None)
    text = f.read_text()
    assert "mode 'psmc' skipped" in text and '| case2_square_wind-nmpc-tuned |' in text and 'plant failed' in text
    # the saturated DSMC deviates 10x the unsaturated one: the claim holds, decided from the bags
    line = next(ln for ln in text.splitlines() if 'DSMC with saturation deviates' in ln and ln.startswith('| '))
    assert '**holds**' in line and 'saturated 0.5 m, unsaturated 0.05 m' in line
    assert 'nmpc run failed' in text
    figs = sorted(p.name for p in (out / 'figures').glob('*.png'))
    assert figs == sorted(f'case2_square_wind-tuned-{k}.png' for k in ('error', 'inputs', 'overview-dsmc',
                                                                       'overview-dsmc-sat', 'path3d', 'tracking'))
    for p in figs:
        assert f'(figures/{p})' in text
    data = json.loads((out / 'metrics.json').read_text())
    assert len(data['runs']) == 3 and data['claims']['tuned'][0]['id'] == CLAIM_IDS[0]


def test_watch_returns_when_the_run_ends(tmp_path):
    p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(0.3)'])
    buf = io.StringIO()
    assert watch(tmp_path / 'nobag', 10.0, p.pid, 'x', interval=0.05, stream=buf) == 0
    p.wait()


def test_claim_sentences_follow_the_verdicts():
    """The demo's sentences (analyze --claims): one per decided claim, the verdict evaluate_claims
    gave, never one for a claim the runs cannot decide; a claim decided on part of its runs says so."""
    case2 = [m for m in paper_world() if m['scenario'] == 'case2_square_wind' and not m['saturate']]
    claims = evaluate_claims(case2, 'tuned', span=SPAN)
    lines = claim_sentences(claims, case2, width=100)
    assert lines and max(map(len, lines)) <= 100
    sentences = ' '.join(ln.strip() for ln in lines).split('- ')[1:]
    decided = [c for c in claims if c['verdict'] != 'not tested']
    assert len(sentences) == len(decided) < len(claims)
    for c, s in zip(decided, sentences):
        assert s.startswith(c['claim']) and f": {c['verdict'].upper()} " in s
    psmc = next(s for c, s in zip(decided, sentences) if c['id'] == 'psmc_within_bounds')
    assert 'on the runs made (case2_square_wind' in psmc
    broken = BREAKS['dsmc_psmc_track_wind_case2'](copy.deepcopy(case2))
    text = ' '.join(claim_sentences(evaluate_claims(broken, 'tuned', span=SPAN), broken))
    assert 'DSMC and PSMC track under wind (case 2) (Sec. 3.2, Fig. 5(a)-(d), (i)): DOES NOT HOLD here' in text

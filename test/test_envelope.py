"""Robustness envelopes: the Wilson interval, bisection and its boundary interval on synthetic
survival, Sobol indices on the Ishigami function, the failure rule either side of each threshold,
the axes on the scenario schema (defaults unchanged bit for bit), the report's verdicts on
synthetic runs, and an envelope equal row for row to the same runs flown by ``campaign``, resumed
after kill -9 without flying a recorded run again."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_psmc.campaign.results import MACHINE_COLUMNS_PREFIX
from quad_psmc.campaign.runner import divergence_reason
from quad_psmc.core.disturbances import UncertaintySchedule
from quad_psmc.envelope.axes import AXES, AxisError, CASE3_DU, apply_values, parse_axis, resolve_axes
from quad_psmc.envelope.design import EnvelopeConfig, base_scenario
from quad_psmc.envelope.failure import FailureRule
from quad_psmc.envelope.report import report_lines
from quad_psmc.envelope.search import Search
from quad_psmc.envelope.sobol import indices, ishigami, ishigami_indices, saltelli
from quad_psmc.envelope.stats import Boundary, Survival, boundary, compare, wilson
from quad_psmc.envelope.summary import sobol_indices
from quad_psmc.envelope.table import EnvelopeTable, envelope_row, read_rows
from quad_psmc.io.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


# --- statistics ----------------------------------------------------------------------------------
def test_wilson_interval_hand_cases():
    # 9 of 10, z = 1.96: centre (0.9 + 1.9208/10) / 1.38415 = 0.78898, half-width
    # 1.96 sqrt(0.009 + 0.0009604) / 1.38415 = 0.19314 (hand), the textbook [0.5958, 0.9821]
    lo, hi = wilson(9, 10)
    assert lo == pytest.approx(0.59585, abs=5e-5) and hi == pytest.approx(0.98212, abs=5e-5)
    assert wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=5e-5)       # z^2 / (n + z^2) = 3.8415/13.8415
    assert wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=5e-5)
    # with 10 seeds, 9 survivors are the fewest whose interval clears 1/2; 8 are not enough
    assert Survival(1.0, 9, 10).clearly_survives and not Survival(1.0, 8, 10).clearly_survives
    assert Survival(1.0, 1, 10).clearly_fails and not Survival(1.0, 2, 10).clearly_fails
    assert wilson(10, 10) == (pytest.approx(0.72247, abs=5e-5), 1.0) and wilson(0, 7)[0] == 0.0
    assert all(math.isnan(v) for v in wilson(0, 0))


def _walk(search, p_of, seeds, rng):
    """Fly a search against the survival probability ``p_of`` (``seeds`` Bernoulli draws per probe)."""
    flown = {}
    while True:
        visited, nxt = search.walk(lambda v: flown.get(v, (None,))[0])
        if nxt is None:
            return visited, flown
        k = int((rng.random(seeds) < p_of(nxt)).sum()) if rng is not None else int(round(p_of(nxt) * seeds))
        flown[nxt] = (k / seeds, k)


def test_bisection_brackets_a_known_step_boundary():
    s = Search('x', 0.0, 8.0, depth=3)             # grid 1, 2, ..., 8
    visited, flown = _walk(s, lambda x: 1.0 if x < 5.3 else 0.0, 10, None)
    assert visited == [8.0, 4.0, 6.0, 5.0] and len(visited) == s.max_probes()
    b = boundary([Survival(0.0, 10, 10)] + [Survival(v, k, 10) for v, (_, k) in flown.items()])
    assert (b.low, b.high) == (5.0, 6.0) and 5.0 <= b.estimate <= 6.0
    # downwards from the nominal value, the same in mirror image
    s = Search('x', 0.0, -8.0, depth=3)
    visited, _ = _walk(s, lambda x: 1.0 if x > -2.6 else 0.0, 10, None)
    assert visited == [-8.0, -4.0, -2.0, -3.0]
    # survives the whole range: one probe, the boundary lies beyond it
    visited, flown = _walk(Search('x', 0.0, 8.0, 3), lambda x: 1.0, 10, None)
    assert visited == [8.0]
    b = boundary([Survival(0.0, 10, 10), Survival(8.0, 10, 10)])
    assert b.censored and b.low == 8.0 and b.high == math.inf


def test_boundary_interval_covers_a_smooth_boundary_at_least_95_percent():
    rng = np.random.default_rng(1)
    true, width, hits, err = 3.1, 0.4, 0, []
    p_of = lambda x: 1.0 / (1.0 + math.exp((x - true) / width))   # noqa: E731
    for _ in range(300):
        _, flown = _walk(Search('x', 0.0, 8.0, depth=3), p_of, 10, rng)
        nominal = int((rng.random(10) < p_of(0.0)).sum())
        b = boundary([Survival(0.0, nominal, 10)] + [Survival(v, k, 10) for v, (_, k) in flown.items()])
        hits += b.low <= true <= b.high
        err.append(abs(b.estimate - true))
    assert hits / 300 >= 0.95
    assert np.median(err) < 0.5      # within half a grid step (1.0) typically


def test_compare_boundaries():
    near, far = Boundary(1.0, 0.5, 1.5, 4), Boundary(3.0, 2.5, 3.5, 4)
    beyond = Boundary(None, 8.0, math.inf, 1)
    assert compare(far, near) == 'holds' and compare(near, far) == 'does not hold'
    assert compare(Boundary(1.2, 0.9, 2.6, 4), far) == 'inconclusive'
    assert compare(beyond, far) == 'holds' and compare(far, beyond) == 'does not hold'
    assert compare(beyond, Boundary(None, 8.0, math.inf, 1)) == 'not tested'


def test_sobol_indices_of_the_ishigami_function():
    a, b, ab = saltelli(3, 11, seed=0)
    to = lambda u: -math.pi + 2 * math.pi * u     # noqa: E731
    ind = indices(ishigami(to(a)), ishigami(to(b)), [ishigami(to(m)) for m in ab], n_boot=100)
    first, total = ishigami_indices()
    assert first == pytest.approx([0.3139, 0.4424, 0.0], abs=1e-4)         # the published values
    assert total == pytest.approx([0.5576, 0.4424, 0.2437], abs=1e-4)
    assert ind.first == pytest.approx(first, abs=0.03)
    assert ind.total == pytest.approx(total, abs=0.03)
    assert np.all(ind.total_ci[:, 0] <= total + 0.01) and np.all(ind.total_ci[:, 1] >= total - 0.01)
    assert a.shape == (2048, 3) and np.all(ab[1][:, [0, 2]] == a[:, [0, 2]]) and np.all(ab[1][:, 1] == b[:, 1])
    flat = indices(np.ones(8), np.ones(8), [np.ones(8)], n_boot=10)      # nothing varies: nothing to apportion
    assert flat.variance == 0 and math.isnan(flat.total[0])


# --- the failure rule ----------------------------------------------------------------------------
def test_failure_rule_either_side_of_each_threshold():
    rule = FailureRule(prmse_cap_cm=30.0)
    run = {'status': 'finished', 'bound_violations_cmd.any_steps': 0}
    assert rule.outcome(dict(run, prmse_cm=29.99)) == 'survived' and rule.failed(dict(run, prmse_cm=30.0)) is False
    assert rule.outcome(dict(run, prmse_cm=30.01)) == 'prmse_cap' and rule.failed(dict(run, prmse_cm=30.01)) is True
    assert rule.outcome(dict(run, prmse_cm=float('nan'))) == 'prmse_cap'
    assert rule.outcome(dict(run, status='diverged', prmse_cm=1.0)) == 'diverged'
    assert rule.failed(dict(run, status='fault', prmse_cm=1.0)) is None
    # the realism profile's estimator diverged: the campaign records a fault; the flight failed
    from quad_psmc.core.estimator import EstimatorDiverged
    from quad_psmc.campaign.runner import one_line
    lost = dict(run, status='fault', reason=one_line(EstimatorDiverged('estimator diverged at t=0.98 s')))
    assert rule.outcome(lost) == 'estimator' and rule.failed(lost) is True
    assert rule.failed(dict(run, status='fault', reason='KilledWorker: worker died')) is None
    # divergence: the campaign engine's stop, at the rule's limit
    x = np.zeros(12)
    assert divergence_reason(1.0, x, 9.99, rule.divergence_limit_m) is None
    assert divergence_reason(1.0, x, 10.01, rule.divergence_limit_m) is not None
    # eq. 28: a separate outcome that changes nothing about survival
    outside = dict(run, prmse_cm=5.0, **{'bound_violations_cmd.any_steps': 3})
    assert rule.cmd_outside(outside) is True and rule.failed(outside) is False
    assert rule.cmd_outside(dict(run, prmse_cm=5.0)) is False and rule.cmd_outside({'status': 'fault'}) is None
    assert '30 cm' in ' '.join(rule.as_dict()['definition'])
    with pytest.raises(ValueError):
        FailureRule(prmse_cap_cm=0)


# --- axes on the scenario schema -----------------------------------------------------------------
def test_new_uncertainty_scalars_leave_the_schedule_bit_for_bit_unchanged():
    kw = dict(mass_window=(10.0, 30.0), amplitude=0.4, frequency=0.5, du_window=(40.0, 50.0),
              du=(2.0, 0.5, 0.5, 0.05), seed=5)
    old, new = UncertaintySchedule(**kw), UncertaintySchedule(**kw, inertia_error=0.0, du_scale=1.0)
    inertia = (0.0075, 0.0075, 0.013)
    for t in np.arange(0.0, 60.0, 0.01):
        a, b = old.at(float(t), 0.65, inertia), new.at(float(t), 0.65, inertia)
        fac = 1 + 0.4 * math.sin(0.5 * t)
        if 'inertia' in a:                     # the formula before the new scalars existed
            assert a['inertia'] == tuple(fac * i for i in inertia) and a['mass'] == 0.65 * (fac + old.gamma)
        if 'input_disturbance' in a:
            assert a['input_disturbance'] == (2.0, 0.5, 0.5, 0.05)
        assert a == b
    moved = UncertaintySchedule(**kw, inertia_error=0.5, du_scale=2.0)
    assert moved.at(20.0, 0.65, inertia)['inertia'] == pytest.approx(
        tuple((1 + 0.4 * math.sin(10.0) + 0.5) * i for i in inertia), rel=1e-15)
    assert moved.at(45.0, 0.65, inertia)['input_disturbance'] == (4.0, 1.0, 1.0, 0.1)
    # no shipped scenario names the new keys, so each loads exactly as before
    for f in (ROOT / 'config' / 'scenarios').glob('*.yaml'):
        u = load_scenario(str(f)).get('uncertainty') or {}
        assert 'inertia_error' not in u and 'du_scale' not in u


def test_axes_set_documented_scalars_and_refuse_what_does_not_fit(tmp_path):
    name, raw = base_scenario('case2_square_wind', {})
    axes = {a.name: a for a in resolve_axes([(n, None, None) for n in AXES if n != 'sensor_noise'], raw)}
    assert axes['wind_force'].nominal == 0.2 and axes['gust'].nominal == pytest.approx(15.4333)
    assert axes['mass_error'].nominal == 0.0 and axes['input_dist'].nominal == 0.0   # case 2 has neither
    s = apply_values(raw, {'wind_force': 0.7, 'wind_torque': 3.0, 'gust': 30.0, 'mass_error': -0.2,
                           'inertia_error': 0.5, 'input_dist': 1.5})
    f = tmp_path / 'probe.yaml'
    f.write_text(yaml.safe_dump(s))
    r = load_scenario(str(f))
    assert r['wind']['force_gain'] == [0.7] * 3 and r['wind']['torque_gain'] == [0.06, 0.06, 0.006]
    assert r['wind']['w20'] == 30.0
    u = r['uncertainty']
    assert u['mass_window'] == [0.0, 50.0] and u['amplitude'] == 0.0 and u['gamma'] == -0.2
    assert u['inertia_error'] == 0.5 and u['du_scale'] == 1.5 and u['du'] == list(CASE3_DU)
    assert u['du_window'] == [0.0, 50.0]
    assert raw.get('uncertainty') is None                      # the base is left as it was
    _, case3 = base_scenario('case3_helix_mismatch', {})
    with pytest.raises(AxisError, match='Dryden gusts'):
        resolve_axes([('wind_force', None, None)], case3)
    c3 = {a.name: a for a in resolve_axes([('mass_sine', None, None), ('input_dist', None, None)], case3)}
    assert c3['mass_sine'].nominal == 0.4 and c3['input_dist'].nominal == 1.0     # case 3's own values
    with pytest.raises(AxisError, match='does not contain'):
        resolve_axes([parse_axis('wind_force=0.5:2')], raw)
    with pytest.raises(AxisError, match='outside'):
        resolve_axes([parse_axis('mass_error=-0.9:0.5')], raw)
    with pytest.raises(AxisError, match='unknown axis'):
        parse_axis('wind=0:1')


def test_realism_axes_move_one_value_of_the_profile(tmp_path):
    _, raw = base_scenario('case2_square_wind', {})
    ideal = {a.name: a for a in resolve_axes([('cmd_delay', None, None), ('motor_tau', None, None)], raw)}
    assert ideal['cmd_delay'].nominal == 0 and ideal['motor_tau'].nominal == 0
    real = dict(raw, realism='realistic')
    axes = {a.name: a for a in resolve_axes([(n, None, None) for n in ('cmd_delay', 'motor_tau', 'sensor_noise')],
                                            real)}
    assert axes['cmd_delay'].nominal == 1 and axes['motor_tau'].nominal == 0.025   # config/realism/realistic.yaml
    f = tmp_path / 'p.yaml'
    f.write_text(yaml.safe_dump(apply_values(real, {'cmd_delay': 2.6, 'motor_tau': 0.05, 'sensor_noise': 4.0})))
    prof = load_scenario(str(f))['realism']
    base = load_scenario('case2_square_wind')
    assert prof['actuators'] == {'motor_tau_s': 0.05, 'motor_slew_rps2': None, 'cmd_delay_steps': 3}
    assert prof['sensors']['position']['std'] == pytest.approx(4 * 0.0035355)
    assert prof['sensors']['rate']['bias_walk'] == pytest.approx(4 * 3.8785e-5)
    assert prof['state_source'] == 'estimate' and 'realism' not in base
    # a whole-number axis bisects on whole numbers; a value met twice is one probe
    assert Search('cmd_delay', 0.0, 8.0, 2).grid() == [2.0, 4.0, 6.0, 8.0]
    assert Search('cmd_delay', 0.0, 3.0, 2).grid() == [1.0, 2.0, 2.0, 3.0]


# --- the report on synthetic runs ----------------------------------------------------------------
def _synthetic_envelope(folder: Path, fail_at: dict, nominal: dict | None = None) -> EnvelopeConfig:
    """An envelope folder whose runs are made up: along wind_force, mode m fails (every seed) from
    ``fail_at[m]`` on; the searches walk exactly as the envelope's would. ``nominal[m]``: the
    nominal probe's (status, PRMSE cm) per seed instead."""
    name, raw = base_scenario('case2_square_wind', {})
    axes = tuple(resolve_axes([parse_axis('wind_force=0.2:1.8')], raw))
    cfg = EnvelopeConfig('case2_square_wind', name, raw, ('dsmc', 'nmpc', 'psmc'), 'tuned', tuple(range(10)), axes,
                         depth=3)
    rows = {}

    def survival(probe, mode):
        return rows[(probe, mode)] if (probe, mode) in rows else None
    while True:
        flights = cfg.flights(survival)
        new = [(n, p, m) for n, (p, ms) in flights.items() for m in ms if (n, m) not in rows]
        if not new:
            break
        for n, p, m in new:
            v = dict(p.values).get('wind_force', 0.2)
            rows[(n, m)] = 0.0 if v >= fail_at[m] else 1.0
    folder.mkdir()
    (folder / 'envelope.json').write_text(json.dumps(cfg.as_dict()))
    table, flights = EnvelopeTable(folder, axes), cfg.flights(survival)
    out = []
    for (n, m), surv in rows.items():
        for seed in cfg.seeds:
            status, prmse = ('finished', 5.0) if surv else ('diverged', 200.0)
            if nominal and m in nominal and n.endswith('@nominal'):
                status, prmse = nominal[m][seed]
            run = {'scenario': n, 'mode': m, 'gain_set': 'tuned', 'seed': seed, 'status': status, 'prmse_cm': prmse,
                   'bound_violations_cmd.any_steps': 0}
            out.append(envelope_row(run, flights[n][0], axes, cfg.failure))
    table.rewrite(out)
    return cfg


def test_report_decides_the_claim_from_the_boundaries(tmp_path):
    _synthetic_envelope(tmp_path / 'a', {'dsmc': 0.65, 'nmpc': 1.05, 'psmc': 1.45})
    lines = report_lines(tmp_path / 'a')
    row = next(ln for ln in lines if ln.startswith('| wind_force'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    # grid step 0.2: DSMC fails from 0.8 on (survives 0.6), NMPC from 1.2, PSMC from 1.6
    assert cells[4].endswith('[0.6, 0.8]') and cells[5].endswith('[1, 1.2]') and cells[6].endswith('[1.4, 1.6]')
    assert cells[7:] == ['holds', 'holds', '**holds**']
    assert any('overall **holds**' in ln for ln in lines)
    _synthetic_envelope(tmp_path / 'b', {'dsmc': 9.0, 'nmpc': 1.05, 'psmc': 0.65})
    cells = [c.strip() for c in next(ln for ln in report_lines(tmp_path / 'b')
                                     if ln.startswith('| wind_force')).strip('|').split('|')]
    assert cells[4].startswith('beyond 1.8') and cells[7:] == ['does not hold', 'does not hold', '**does not hold**']
    _synthetic_envelope(tmp_path / 'c', {'dsmc': 9.0, 'nmpc': 9.0, 'psmc': 9.0})
    assert any('overall **not tested**' in ln for ln in report_lines(tmp_path / 'c'))
    # survival and PRMSE at the nominal probe: every synthetic nominal run survives with 5 cm
    nominal = [c.strip() for c in next(ln for ln in lines if ln.startswith('| DSMC |')).strip('|').split('|')]
    assert nominal[:4] == ['DSMC', '10/10', '[0.722, 1]', '5 / 5']
    _synthetic_envelope(tmp_path / 'd', {'dsmc': 0.1, 'nmpc': 9.0, 'psmc': 9.0})   # DSMC diverges at nominal
    nominal = [c.strip() for c in next(ln for ln in report_lines(tmp_path / 'd')
                                       if ln.startswith('| DSMC |')).strip('|').split('|')]
    assert nominal[:4] == ['DSMC', '0/10', '[0, 0.278]', 'none finished']
    # a cap inside the nominal spread: 4 of 10 finished runs over the 100 cm cap, one run diverged;
    # the cell shows what the finished runs flew, not only that they failed
    runs = [('finished', 10.0 + 20 * k) for k in range(9)] + [('diverged', 900.0)]   # 10, 30, ..., 170 cm
    _synthetic_envelope(tmp_path / 'e', {'dsmc': 9.0, 'nmpc': 9.0, 'psmc': 9.0}, nominal={'dsmc': runs})
    nominal = [c.strip() for c in next(ln for ln in report_lines(tmp_path / 'e')
                                       if ln.startswith('| DSMC |')).strip('|').split('|')]
    assert nominal[:4] == ['DSMC', '5/10', '[0.237, 0.763]', '90 / 170 (4 over the cap, 1 did not finish)']


def test_sobol_rows_of_an_envelope_find_the_one_factor_that_matters(tmp_path):
    """Runs made up so that only wind_force decides failure: its indices come out near 1, the mass
    error's total index exactly 0 (each AB_i row differs from A in axis i alone)."""
    name, raw = base_scenario('case2_square_wind', {})
    axes = tuple(resolve_axes([parse_axis('wind_force=0.2:1.8'), parse_axis('mass_error=-0.5:0.5')], raw))
    cfg = EnvelopeConfig('case2_square_wind', name, raw, ('psmc',), 'tuned', (0, 1, 2), axes, sobol_m=7)
    points = cfg.sobol_points()
    assert len(points) == 128 * 4 and {p.seeds for _, _, p in points} == {(0,), (1,), (2,)}
    out = []
    for _, _, p in points:
        v = dict(p.values)
        fail = v['wind_force'] > 1.0
        run = {'scenario': p.name(name), 'mode': 'psmc', 'gain_set': 'tuned', 'seed': p.seeds[0],
               'status': 'diverged' if fail else 'finished', 'prmse_cm': 50.0 if fail else 10.0 + 10 * v['mass_error']}
        out.append(envelope_row(run, p, axes, cfg.failure))
    EnvelopeTable(tmp_path, axes).rewrite(out)
    idx = sobol_indices(cfg, read_rows(tmp_path / 'envelope.csv'), 'psmc')
    fail = idx['failure']
    assert fail.total[1] == 0
    assert fail.first[0] == pytest.approx(1.0, abs=0.15) and fail.total[0] == pytest.approx(1.0, abs=0.1)
    assert idx['prmse'].total[1] > 0          # the capped PRMSE does depend on the mass error


# --- on the campaign engine ----------------------------------------------------------------------
def _cli(module, *args, timeout=300):
    return subprocess.run([sys.executable, '-m', f'quad_psmc.cli.{module}', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT, env=os.environ.copy())


#: four seconds of the case-2 square with its gusts from 0.5 s on: DSMC, one axis, depth 1
SHORT = ['--param', 'duration=4', '--param', 'wind.t_on=0.5', '--param', 'wind.t_off=4',
         '--param', 'wind.ramp_time=0.2']
ENV_ARGS = ['--modes', 'dsmc', *SHORT, '--axis', 'wind_force=0.2:6', '--depth', '1', '--workers', '1']


def _rows(path: Path) -> dict:
    with open(path, newline='') as f:
        return {(r['scenario'], r['mode'], r['seed']): r for r in csv.DictReader(f)}


def _same(a: dict, b: dict, skip=()) -> dict:
    return {k: v for k, v in a.items() if not k.startswith(MACHINE_COLUMNS_PREFIX) and k not in skip}


@pytest.fixture(scope='module')
def flown(tmp_path_factory):
    out = tmp_path_factory.mktemp('env') / 'e'
    r = _cli('envelope', *ENV_ARGS, '--seeds', '0-1', '--out', out)
    assert r.returncode == 0, r.stderr
    return out


def test_envelope_rows_equal_the_same_runs_flown_by_campaign(flown, tmp_path):
    env = _rows(flown / 'runs.csv')
    probes = sorted({k[0] for k in env})
    assert probes == ['case2_square_wind@nominal', 'case2_square_wind@wind_force=3.1',
                      'case2_square_wind@wind_force=6']
    lines = list(csv.DictReader(open(flown / 'envelope.csv')))
    assert len(lines) == len(env) == 6 and {ln['outcome'] for ln in lines} >= {'survived'}
    files = ','.join(str(flown / 'scenarios' / f'{p}.yaml') for p in probes)
    r = _cli('campaign', '--scenarios', files, '--modes', 'dsmc', '--seeds', '0-1', '--out', tmp_path / 'c',
             '--workers', '1')
    assert r.returncode == 0, r.stderr
    camp = _rows(tmp_path / 'c' / 'runs.csv')
    assert camp.keys() == env.keys()
    for k in env:
        assert _same(camp[k], env[k]) == _same(env[k], env[k]), k
    # and the ordinary --param route flies the same run (only the scenario's name differs)
    r = _cli('campaign', '--scenarios', 'case2_square_wind', '--modes', 'dsmc', '--seeds', '1', '--out',
             tmp_path / 'p', '--workers', '1', *SHORT, '--param', 'wind.force_gain=3.1')
    assert r.returncode == 0, r.stderr
    (row,) = _rows(tmp_path / 'p' / 'runs.csv').values()
    ref = env[('case2_square_wind@wind_force=3.1', 'dsmc', '1')]
    assert _same(row, row, {'scenario', 'overrides'}) == _same(ref, ref, {'scenario', 'overrides'})


def test_envelope_resumes_after_kill_9_without_flying_a_recorded_run_again(flown, tmp_path, capsys):
    out = tmp_path / 'killed'
    args = [*ENV_ARGS, '--seeds', '0-9', '--out', str(out)]
    p = subprocess.Popen([sys.executable, '-m', 'quad_psmc.cli.envelope', *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and p.poll() is None:
        if len(list((out / 'runs').glob('*/row.json'))) >= 4 if (out / 'runs').is_dir() else False:
            break
        time.sleep(0.02)
    assert p.poll() is None, 'the envelope ended before it could be killed'
    p.send_signal(signal.SIGKILL)
    p.wait()
    recorded = {d.name: (d / 'row.json').read_bytes() for d in (out / 'runs').iterdir() if (d / 'row.json').exists()}
    assert 4 <= len(recorded) < 30
    from quad_psmc.cli.envelope import main
    assert main(args) == 2 and '--resume' in capsys.readouterr().err
    r = _cli('envelope', *args, '--resume')
    assert r.returncode == 0, r.stderr
    for name, content in recorded.items():
        assert (out / 'runs' / name / 'row.json').read_bytes() == content, name
    rows = _rows(out / 'runs.csv')
    assert len(rows) == 30 and len(list(csv.DictReader(open(out / 'envelope.csv')))) == 30
    # envelope.csv lists the probes in one order, whatever was interrupted
    order = list(dict.fromkeys(r['probe'] for r in csv.DictReader(open(out / 'envelope.csv'))))
    assert order == list(dict.fromkeys(r['probe'] for r in csv.DictReader(open(flown / 'envelope.csv'))))
    ref = _rows(flown / 'runs.csv')
    for k in ref:                                     # seeds 0-1 are the same runs as the uninterrupted ones
        assert _same(rows[k], ref[k]) == _same(ref[k], ref[k]), k
    assert main([*ENV_ARGS, '--seeds', '0-4', '--out', str(out), '--resume']) == 2
    assert "another 'seeds'" in capsys.readouterr().err


@pytest.mark.parametrize('args, words', [
    (['--axis', 'wind=0:1'], ['unknown axis']),
    (['--axis', 'wind_force=2:0.2'], ['LO must be below HI']),
    (['--axis', 'wind_force=0.5:2'], ['does not contain']),
    (['--scenario', 'case3_helix_mismatch', '--axis', 'gust'], ['Dryden gusts']),
    (['--sobol', '12'], ['power of two']),
    (['--axis', 'wind_force', '--slice', 'wind_force,gust'], ["'gust' is not one of"]),
    (['--modes', 'xyz'], ['xyz']),
    (['--gain-set', 'nosuchset'], ['nosuchset']),
    (['--seeds', '3-1'], ['seed']),
    (['--realism', 'nope'], ['unknown realism profile']),
    (['--axis', 'sensor_noise'], ['no sensors', '--realism realistic']),
])
def test_bad_arguments_one_line_exit_2(tmp_path, capsys, args, words):
    from quad_psmc.cli.envelope import main
    assert main([*args, '--out', str(tmp_path / 'e')]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith('envelope: error: ') and all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / 'e').exists()


def test_summary_command_writes_the_section_and_figures(flown, tmp_path):
    assert (flown / 'envelope.md').read_text().startswith('## Where each controller fails')   # the run wrote it
    r = _cli('envelope_summary', flown, '--out', tmp_path / 'docs')
    assert r.returncode == 0, r.stderr
    out = tmp_path / 'docs'
    md = (out / 'envelope.md').read_text()
    assert md == (flown / 'envelope.md').read_text() and '| wind_force |' in md
    assert (out / 'envelope.csv').read_bytes() == (flown / 'envelope.csv').read_bytes()
    assert (out / 'figures' / 'survival_wind_force.png').stat().st_size > 5000
    s = json.loads((out / 'envelope_summary.json').read_text())
    (b,) = s['boundaries']
    assert b['axis'] == 'wind_force' and [p['value'] for p in b['probes']] == [0.2, 3.1, 6.0]
    r = _cli('envelope_summary', tmp_path / 'nothing')
    assert r.returncode == 2 and r.stderr.count('\n') == 1 and 'not an envelope folder' in r.stderr


@pytest.mark.ros
def test_a_probe_with_the_new_scalars_flies_the_same_in_the_graph(tmp_path):
    """The plant node takes inertia_error and du_scale as the in-process loop does: the graph
    engine's row of an envelope probe equals the in-process one (position metrics to 1e-6 m)."""
    _, raw = base_scenario('case3_helix_mismatch', {'duration': 6.0, 'uncertainty.mass_window': [1.0, 5.0],
                                                    'uncertainty.du_window': [3.0, 6.0]})
    f = tmp_path / 'probe.yaml'
    f.write_text(yaml.safe_dump(apply_values(raw, {'inertia_error': 1.5, 'input_dist': 2.0}), sort_keys=False))
    rows = {}
    for engine in ('inproc', 'graph'):
        r = _cli('campaign', '--scenarios', f, '--modes', 'dsmc', '--seeds', '0', '--engine', engine,
                 '--workers', '1', '--out', tmp_path / engine)
        assert r.returncode == 0, r.stderr
        (rows[engine],) = _rows(tmp_path / engine / 'runs.csv').values()
    i, g = rows['inproc'], rows['graph']
    assert i['status'] == g['status'] == 'finished'
    assert abs(float(i['prmse_cm']) - float(g['prmse_cm'])) * 0.01 < 1e-6
    assert abs(float(i['max_position_error_m']) - float(g['max_position_error_m'])) < 1e-6
    for k in ('cse.T', 'cee.tau_x', 'cee.tau_z'):
        assert float(g[k]) == pytest.approx(float(i[k]), rel=1e-6), k
    # and the scalars acted: the same probe without them is another run
    f.write_text(yaml.safe_dump(raw, sort_keys=False))
    r = _cli('campaign', '--scenarios', f, '--modes', 'dsmc', '--seeds', '0', '--workers', '1', '--out', tmp_path / 'o')
    assert r.returncode == 0, r.stderr
    (o,) = _rows(tmp_path / 'o' / 'runs.csv').values()
    assert abs(float(o['prmse_cm']) - float(i['prmse_cm'])) > 1.0


def test_the_most_sensitive_factor_is_named_only_when_its_interval_stands_apart():
    from quad_psmc.envelope.report import most_sensitive
    names = ['wind_force', 'mass_error', 'gust']
    assert most_sensitive(names, [0.8, 0.1, 0.05], [[0.6, 0.95], [0.0, 0.3], [0.0, 0.2]]) == 'wind_force'
    # a second factor whose interval reaches the first's: not resolved, both named
    assert most_sensitive(names, [0.8, 0.5, 0.05], [[0.6, 0.95], [0.2, 0.7], [0.0, 0.2]]) == \
        'not resolved: wind_force, mass_error'
    # the few-sample case of a nearly constant output: every interval from 0 to about 1
    assert most_sensitive(names, [0.516, 0.516, 0.0], [[0.0, 1.05], [0.0, 2.03], [0.0, 0.0]]) == \
        'not resolved: wind_force, mass_error'
    assert most_sensitive(names, [0.0, 0.0, 0.0], [[0, 0]] * 3) == 'none (no total index above 0)'


"""The ROS 2 node graph end to end: run_scenario.sh in lockstep, the bag it leaves, determinism,
agreement with the in-process loop, and clear failures."""
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import run_scenario
from conftest import tuned
import yaml

from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import read_run
from quad_psmc.io.record import align
from quad_psmc.io.config import gain_set
from quad_psmc.controllers.dsmc import DSMC
from quad_psmc.core.model import QuadParams
from quad_psmc.core.simulation import run_closed_loop
from quad_psmc.core.trajectories import make_trajectory

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros

HELIX = {'description': 'short helix for tests', 'duration': 6.0, 'seed': 3,
         'trajectory': {'kind': 'helix', 'radius': 1.0, 'period': 15.0, 'climb_rate': 0.05, 't_ramp': 3.0}}


@pytest.fixture(scope='module')
def helix_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp('graph')
    scen = d / 'helix_short.yaml'
    scen.write_text(yaml.safe_dump(HELIX))
    runs = []
    # run0 at run_scenario.sh's default scheduling (SCHED_FIFO where allowed), run1 at the normal
    # scheduler: a lockstep run's results must not depend on it
    for i, extra in enumerate([(), ('--rt-priority', '0')]):
        r = run_scenario(scen, 'dsmc', d / f'run{i}', *extra)
        assert r.returncode == 0, r.stderr + r.stdout
        runs.append(d / f'run{i}')
    return runs


def bag_counts(bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return meta, {t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']}


def test_bag_holds_every_contract_topic_with_sim_stamps(helix_runs):
    bag = helix_runs[0] / 'bag'
    data = read_run(bag)
    n = int(HELIX['duration'] / 0.01)
    meta, counts = bag_counts(bag)
    assert meta['storage_identifier'] == 'mcap' and meta['version'] == 9
    assert meta['relative_file_paths'] == ['bag_0.mcap']   # one time-ordered file per run (no split by size)
    # exactly one message per step on each step topic: a run's bag is deterministic
    for topic in (T.POSE, T.TWIST, T.CLOCK, T.CMD, T.ATT_REF, T.APPLIED, T.CTRL_STATUS):
        assert counts[topic] == n, topic
    assert counts[T.REF_POSE] >= n
    assert counts[T.RUN_STATUS] == 1 and data.run_status['message'] == 'finished'
    for topic in (T.POSE, T.CMD, T.APPLIED, T.ATT_REF):
        t = data.series[topic].t_ns
        assert t[0] == 0 and np.all(np.diff(t) == 10_000_000), topic  # every step, sim time, no gaps


def test_same_seed_gives_identical_bags_and_metrics_at_any_priority(helix_runs):
    from quad_psmc.ros.scheduling import DEFAULT_PRIORITY, fifo_refused
    a, b = (json.loads((r / 'metrics.json').read_text()) for r in helix_runs)
    assert a['sched_priority'] == (DEFAULT_PRIORITY if fifo_refused(DEFAULT_PRIORITY) is None else 0)
    assert b['sched_priority'] == 0
    for key in ('prmse_cm', 'armse_deg', 'cse', 'cee', 'max_position_error_m', 'steps'):
        assert a[key] == b[key], key  # bit for bit
    da, db = (read_run(r / 'bag') for r in helix_runs)
    assert bag_counts(helix_runs[0] / 'bag')[1] == bag_counts(helix_runs[1] / 'bag')[1]
    for topic in da.series:
        assert np.array_equal(da.series[topic].values, db.series[topic].values), topic


def test_graph_equals_the_in_process_loop(helix_runs):
    """The lockstep graph computes exactly what the plain Python loop computes (up to the
    quaternion round trip of the pose message)."""
    p = QuadParams()
    sim = run_closed_loop(DSMC(p, 0.01, gain_set('tuned', 'dsmc')),
                          make_trajectory('helix', **{k: v for k, v in HELIX['trajectory'].items() if k != 'kind'}),
                          HELIX['duration'], substeps=5)
    data = read_run(helix_runs[0] / 'bag')
    _, a = align(data, [T.POSE, T.CMD])
    n = len(sim.t)
    assert np.max(np.abs(a[T.CMD][:n] - sim.u_cmd)) < 1e-7
    assert np.max(np.abs(a[T.POSE][:n, :3] - sim.x[:, [0, 2, 4]])) < 1e-9
    m = json.loads((helix_runs[0] / 'metrics.json').read_text())
    assert m['prmse_cm'] == pytest.approx(100 * np.sqrt(np.mean(
        np.sum((sim.ref_pos - sim.x[:, [0, 2, 4]])**2, axis=1)[:n])), rel=1e-3, abs=1e-6)


def test_metrics_json_has_the_contract_keys(helix_runs):
    m = json.loads((helix_runs[0] / 'metrics.json').read_text())
    for key in ('prmse_cm', 'armse_deg', 'cse', 'cee', 'compute_time_ms', 'max_position_error_m', 'steps'):
        assert key in m
    assert len(m['cse']) == 4 and len(m['cee']) == 4
    assert set(m['compute_time_ms']) == {'mean', 'p50', 'p99', 'max'}
    assert m['steps'] == 600 and m['prmse_cm'] < 1.0
    assert 0 < m['compute_time_ms']['p50'] < 20


def test_bogus_mode_exits_nonzero_with_one_line(tmp_path):
    r = subprocess.run(['ros2', 'run', 'quad_psmc', 'controller', '--ros-args', '-p', 'mode:=bogus'],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert 'bogus' in lines[0] and 'dsmc' in lines[0] and 'nmpc' in lines[0] and 'psmc' in lines[0]


def test_run_scenario_rejects_bad_arguments(tmp_path):
    r = run_scenario('no_such_scenario', 'dsmc', tmp_path / 'x')
    assert r.returncode == 2 and "unknown scenario 'no_such_scenario'" in r.stderr
    r = run_scenario('hover', 'bogus', tmp_path / 'y')
    assert r.returncode == 2 and "unknown mode 'bogus'" in r.stderr


@pytest.fixture(scope='module')
def case2_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp('case2')
    runs = {}
    for name, seed in (('a', 1), ('b', 1), ('c', 2)):
        r = run_scenario('case2_square_wind', 'dsmc', d / name, '--seed', str(seed))
        assert r.returncode == 0, r.stderr + r.stdout
        runs[name] = d / name
    return runs


def test_case2_wind_is_deterministic_per_seed(case2_runs):
    a, b, c = (read_run(case2_runs[k] / 'bag') for k in 'abc')
    wa, wb, wc = (x.series[T.WIND] for x in (a, b, c))
    assert len(wa.t_ns) >= 5000
    assert np.array_equal(wa.values, wb.values) and np.array_equal(wa.t_ns, wb.t_ns)
    assert not np.array_equal(wa.values, wc.values)
    # gusts only inside [10, 30] s (docs/model.md §6), so before 10 s the seeds agree: zero wind
    early = wa.t_ns < 10 * 1e9
    assert np.all(wa.values[early] == 0) and np.all(wc.values[early] == 0)
    inside = (wa.t_ns > 11e9) & (wa.t_ns < 29e9)
    assert np.std(wa.values[inside, 0]) > 0.5   # moderate turbulence: sigma_u ~ 3 m/s
    for k in 'abc':   # every message logged at its own stamp: none came after its chunk was written
        assert 'late messages' not in (case2_runs[k] / 'logs' / 'recorder.log').read_text(), k
    ma, mb, mc = (json.loads((case2_runs[k] / 'metrics.json').read_text()) for k in 'abc')
    for key in ('prmse_cm', 'armse_deg', 'cse', 'cee', 'max_position_error_m'):
        assert ma[key] == mb[key], key
    assert ma['prmse_cm'] != mc['prmse_cm']


def test_case2_graph_equals_in_process(case2_runs):
    from quad_psmc.io.scenario import load_scenario
    from quad_psmc.core.simulation import run_scenario_in_process
    s = load_scenario('case2_square_wind')
    sim = run_scenario_in_process(s, DSMC(QuadParams(), 0.01, tuned('dsmc')))
    m = json.loads((case2_runs['a'] / 'metrics.json').read_text())
    assert m['prmse_cm'] == pytest.approx(sim.prmse_cm(), rel=1e-3)
    assert m['prmse_cm'] > 2.0   # the gusts do move it


@pytest.mark.parametrize('mode', ['smc', 'ibc'])
@pytest.mark.parametrize('kind', ['hover', 'line', 'helix', 'figure8', 'square'])
def test_smc_and_ibc_close_the_loop_in_the_graph(tmp_path, mode, kind):
    scen = tmp_path / f'{kind}.yaml'
    scen.write_text(yaml.safe_dump({'duration': 5.0, 'trajectory': {'kind': kind}}))
    r = run_scenario(scen, mode, tmp_path / 'run')
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['mode'] == mode and m['steps'] == 500
    assert m['prmse_cm'] < 0.05 and m['max_position_error_m'] < 0.005

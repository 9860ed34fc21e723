"""The node graph under a realism profile (docs/realism.md): the sensors' and the estimator's
topics in the bag, the applied wrench lagging the command exactly as the actuator model says,
the same run in the graph and in process, lockstep determinism, the ideal profile's bag equal to
today's bit for bit, and a diverging estimate stopping the run with one line."""
import json

import numpy as np
import pytest
import yaml
from conftest import run_scenario

from quad_psmc.core.actuators import RotorActuators
from quad_psmc.core.model import QuadParams
from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import odometry_rows, read_run
from quad_psmc.io.inproc import run_in_process
from quad_psmc.io.realism import load_profile, resolve_realism
from quad_psmc.io.scenario import load_scenario

pytestmark = pytest.mark.ros

HELIX = {'description': 'short helix for tests', 'duration': 1.5, 'seed': 3,
         'trajectory': {'kind': 'helix', 'radius': 1.0, 'period': 15.0, 'climb_rate': 0.05, 't_ramp': 3.0}}
N = 150


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp('realism')
    scen = d / 'helix_short.yaml'
    scen.write_text(yaml.safe_dump(HELIX))
    out = {'scenario': scen}
    for name, extra in (('a', ('--realism', 'realistic')), ('b', ('--realism', 'realistic')),
                        ('ideal', ('--realism', 'ideal')), ('plain', ())):
        r = run_scenario(scen, 'ibc', d / name, *extra)
        assert r.returncode == 0, r.stderr + r.stdout
        out[name] = d / name
    return out


def test_the_bag_holds_sensors_estimate_and_a_lagging_applied_wrench(runs):
    data = read_run(runs['a'] / 'bag')
    for topic in (T.SENSOR_POSE, T.SENSOR_TWIST, T.ODOM, T.APPLIED, T.CMD, T.POSE, T.TWIST):
        t = data.series[topic].t_ns
        assert len(t) == N and t[0] == 0 and np.all(np.diff(t) == 10_000_000), topic
    assert data.types[T.ODOM] == 'nav_msgs/msg/Odometry'
    # the applied wrench is the actuator model's answer to the recorded commands, bit for bit:
    # hover for the first step (one step of delay), then the rotors' 25 ms lag
    prof = load_profile('realistic')
    act = RotorActuators(QuadParams(), 0.01, prof.actuators)
    model = np.array([act.step(u) for u in data.series[T.CMD].values])
    applied, cmd = data.series[T.APPLIED].values, data.series[T.CMD].values
    assert np.array_equal(applied, model)
    assert np.allclose(applied[0], [QuadParams().hover_thrust, 0, 0, 0], atol=1e-9)
    assert np.max(np.abs(applied[1:, 1] - cmd[:-1, 1])) > 1e-4        # lagging, not just shifted
    # the sensors are noisy around the truth, the estimate closer to it than the sensors
    pos, sens, odom = data.series[T.POSE].values, data.series[T.SENSOR_POSE].values, data.series[T.ODOM].values
    sensor_err = np.sqrt(np.mean((sens[:, :3] - pos[:, :3])**2))
    est_err = np.sqrt(np.mean((odom[:, :3] - pos[:, :3])**2))
    assert 0.002 < sensor_err < 0.006 and est_err < sensor_err
    m = json.loads((runs['a'] / 'metrics.json').read_text())
    assert m['realism'] == 'realistic' and 3 < m['estimator']['pose_mean'] < 12
    assert yaml.safe_load((runs['a'] / 'params' / 'controller.yaml').read_text())['/**']['ros__parameters'][
        'state_source'] == 'estimate'


def test_graph_equals_in_process_under_the_realistic_profile(runs):
    s = load_scenario(str(runs['scenario']))
    s['realism'] = resolve_realism('realistic')
    sim = run_in_process(s, 'ibc')
    data = read_run(runs['a'] / 'bag')
    assert np.max(np.abs(data.series[T.CMD].values - sim.u_cmd)) < 1e-7
    assert np.max(np.abs(data.series[T.ODOM].values - odometry_rows(sim.odom))) < 1e-7
    assert np.max(np.abs(data.series[T.SENSOR_TWIST].values - sim.sensor_twist)) < 1e-7
    m = json.loads((runs['a'] / 'metrics.json').read_text())
    assert m['prmse_cm'] == pytest.approx(sim.prmse_cm(), rel=1e-6)


def test_same_seed_same_bag_and_the_ideal_profile_is_todays_bag(runs):
    for x, y in (('a', 'b'), ('ideal', 'plain')):
        da, db = read_run(runs[x] / 'bag'), read_run(runs[y] / 'bag')
        assert set(da.series) == set(db.series), (x, y)
        for topic in da.series:
            assert np.array_equal(da.series[topic].values, db.series[topic].values), (x, y, topic)
            assert np.array_equal(da.series[topic].t_ns, db.series[topic].t_ns), (x, y, topic)
    assert T.ODOM not in read_run(runs['ideal'] / 'bag').series
    ma, mb = (json.loads((runs[k] / 'metrics.json').read_text()) for k in ('ideal', 'plain'))
    for key in ('prmse_cm', 'armse_deg', 'cse', 'cee', 'max_position_error_m', 'chatter_share'):
        assert ma[key] == mb[key], key


def test_a_diverging_estimate_stops_the_run_with_one_line(tmp_path):
    scen = dict(HELIX, duration=2.0, realism={'base': 'realistic', 'sensors': {
        'position': {'std': 0.0035, 'bias_walk': 50.0}}})    # an unmodelled 50 m/sqrt(s) drift
    f = tmp_path / 'drift.yaml'
    f.write_text(yaml.safe_dump(scen))
    r = run_scenario(f, 'ibc', tmp_path / 'run')
    assert r.returncode == 1
    line = [ln for ln in r.stderr.splitlines() if "node 'estimator'" in ln]
    assert len(line) == 1 and 'estimator diverged at t=' in line[0] and 'Traceback' not in r.stderr, r.stderr
    data = read_run(tmp_path / 'run' / 'bag')        # the bag holds the run up to the fault
    assert 5 <= len(data.series[T.ODOM].t_ns) < 200

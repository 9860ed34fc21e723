"""Wind coupling, uncertainty schedule and scenario files: they are faithful, validated and
actually move the vehicle."""
import math

import numpy as np
import pytest
import yaml
from conftest import tuned

from quad_psmc.io.config import ConfigError
from quad_psmc.controllers.dsmc import DSMC
from quad_psmc.core.disturbances import RecordedWind, UncertaintySchedule, WindCoupling, _vec
from quad_psmc.core.model import Plant, QuadParams
from quad_psmc.io.scenario import load_scenario, prepare, scenario_path
from quad_psmc.core.simulation import run_closed_loop, run_scenario_in_process
from quad_psmc.core.trajectories import make_trajectory

P = QuadParams()
SHIPPED = ['hover', 'helix', 'case1_figure8', 'case2_square_wind', 'case3_helix_mismatch', 'table3_line',
           'table3_line_wind']


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_scenarios_load(name):
    s = load_scenario(name)
    assert s['duration'] > 0 and s['trajectory']['kind']


def test_case_windows_follow_the_paper():
    c2, c3 = load_scenario('case2_square_wind'), load_scenario('case3_helix_mismatch')
    assert (c2['wind']['t_on'], c2['wind']['t_off']) == (10.0, 30.0)
    assert c3['uncertainty']['mass_window'] == [10.0, 30.0]
    assert c3['uncertainty']['du_window'] == [40.0, 50.0]
    assert c3['uncertainty']['du'] == [2.0, 0.5, 0.5, 0.05]
    c1 = load_scenario('case1_figure8')
    assert np.degrees(np.array(c1['initial_state'])[[6, 8, 10]]) == pytest.approx([-15, 35, 40])
    assert np.array(c1['initial_state'])[[0, 2, 4]] == pytest.approx([1, -0.5, 0.5])


def test_uncertainty_schedule_by_hand():
    u = UncertaintySchedule(mass_window=(10, 30), du_window=(40, 50), du=(2, 0.5, 0.5, 0.05), seed=7)
    assert -0.125 <= u.gamma <= 0.125
    assert UncertaintySchedule(seed=7).gamma == u.gamma              # seeded
    assert UncertaintySchedule(seed=8).gamma != u.gamma
    assert u.at(5.0, P.m, (1, 1, 1)) == {}
    t = 20.0
    fac = 1 + 0.4 * math.sin(0.5 * t)
    got = u.at(t, P.m, (P.Ix, P.Iy, P.Iz))
    assert got['mass'] == pytest.approx(P.m * (fac + u.gamma))
    assert got['inertia'] == pytest.approx((fac * P.Ix, fac * P.Iy, fac * P.Iz))
    assert u.at(45.0, P.m, (1, 1, 1))['input_disturbance'] == (2, 0.5, 0.5, 0.05)
    with pytest.raises(ValueError, match='du_window'):
        UncertaintySchedule(du_window=(5, 1))


def test_applied_wrench_shows_the_input_disturbance():
    plant = Plant(P, substeps=5)
    u = np.array([P.m * P.g, -0.5, -0.5, -0.05])
    applied = plant.step(u, input_disturbance=(2, 0.5, 0.5, 0.05))
    assert applied == pytest.approx([P.m * P.g + 2, 0, 0, 0], abs=1e-9)   # before the mixer: u + du
    applied = Plant(P).step(u, input_disturbance=(2, 0.5, 0.5, 0.05), disturbance_after_mixer=True)
    assert applied == pytest.approx(P.mixer @ np.clip(np.linalg.solve(P.mixer, u), 0, P.w_max**2)
                                    + np.array([2, 0.5, 0.5, 0.05]))


def test_wind_coupling_force_moves_a_hovering_vehicle_by_hand():
    c = WindCoupling(force_gain=[0.1, 0.2, 0.3], torque_gain=[0.02, 0.02, 0.002])
    f, tq = c.wrench([1.0, -1.0, 2.0, 0.5, 0.0, -1.0])
    assert f == pytest.approx((0.1, -0.2, 0.6)) and tq == pytest.approx((0.01, 0.0, -0.002))
    plant = Plant(P, substeps=5)
    for _ in range(100):   # 1 s of a constant 0.1 N push along x at hover thrust
        plant.step([P.m * P.g, 0, 0, 0], force=f, torque=(0, 0, 0))
    tau = P.m / P.kx
    x = 0.1 / P.kx * (1.0 - tau * (1 - math.exp(-1.0 / tau)))
    assert plant.s[0] == pytest.approx(x, rel=1e-6)
    with pytest.raises(ValueError, match='force_gain'):
        WindCoupling(force_gain=[0.1, -1, 0])


@pytest.mark.parametrize('case,nominal_kind,margin', [('case2_square_wind', 'square', 5.0),
                                                      ('case3_helix_mismatch', 'helix', 5.0)])
def test_disturbances_move_the_vehicle(case, nominal_kind, margin):
    """DSMC (tuned) on case 2 and 3: PRMSE at least `margin` times (and 1 cm more than) the same
    trajectory without the disturbance."""
    s = load_scenario(case)
    disturbed = run_scenario_in_process(s, DSMC(P, 0.01, tuned('dsmc'))).prmse_cm()
    calm = dict(s)
    calm.pop('wind', None)
    calm.pop('uncertainty', None)
    nominal = run_scenario_in_process(calm, DSMC(P, 0.01, tuned('dsmc'))).prmse_cm()
    assert disturbed > margin * nominal and disturbed > nominal + 1.0, (disturbed, nominal)
    assert disturbed < 100.0  # and the tuned DSMC still holds on


def test_same_seed_same_run_different_seed_different_run():
    s = load_scenario('case2_square_wind')
    a = run_scenario_in_process(s, DSMC(P, 0.01, tuned('dsmc')), duration=15.0)
    b = run_scenario_in_process(s, DSMC(P, 0.01, tuned('dsmc')), duration=15.0)
    c = run_scenario_in_process(dict(s, seed=s['seed'] + 1), DSMC(P, 0.01, tuned('dsmc')), duration=15.0)
    assert np.array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
    assert np.array_equal(a.x[:1000], c.x[:1000])   # identical before the gust window opens at 10 s


@pytest.mark.parametrize('patch,msg', [
    ({'durration': 5}, "unknown key 'durration'"),
    ({'duration': -1}, 'duration: must be in'),
    ({'trajectory': {'kind': 'circle'}}, 'trajectory.kind must be one of'),
    ({'trajectory': {'kind': 'helix', 'radiuss': 1}}, "unknown key 'radiuss'"),
    ({'trajectory': {'kind': 'helix', 'radius': 'big'}}, 'trajectory.radius: expected a number'),
    ({'initial_state': {'position': [0, 0]}}, 'initial_state.position: expected a list of 3'),
    ({'uncertainty': {'du': [1, 2]}}, 'uncertainty.du: expected a list of 4'),
    ({'wind': {'w20': 'hurricane'}}, 'w20'),
    ({'wind': {'gust': 1}}, 'gust'),
    ({'seed': 1.5}, 'seed: expected an integer'),
])
def test_malformed_scenario_names_the_bad_key(tmp_path, patch, msg):
    base = yaml.safe_load(scenario_path('helix').read_text())
    base.update(patch)
    f = tmp_path / 'user.yaml'
    f.write_text(yaml.safe_dump(base))
    with pytest.raises(ConfigError, match=msg) as exc:
        load_scenario(str(f))
    assert '\n' not in str(exc.value)


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(ConfigError, match='file not found'):
        load_scenario(str(tmp_path / 'nope.yaml'))
    f = tmp_path / 'bad.yaml'
    f.write_text('duration: [1,\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_scenario(str(f))


def test_prepare_writes_node_parameter_files(tmp_path):
    nodes = prepare(load_scenario('case2_square_wind'), 'dsmc', tmp_path, seed=9)
    assert nodes == ['plant', 'recorder', 'trajectory', 'controller', 'wind']
    wind = yaml.safe_load((tmp_path / 'params' / 'wind.yaml').read_text())['/**']['ros__parameters']
    assert wind['dryden.seed'] == 9 and wind['dryden.t_on'] == 10.0
    plant = yaml.safe_load((tmp_path / 'params' / 'plant.yaml').read_text())['/**']['ros__parameters']
    assert plant['wait_for'] == ['recorder', 'trajectory', 'controller', 'wind'] and plant['duration'] == 50.0
    with pytest.raises(ConfigError, match="unknown mode 'x'"):
        prepare(load_scenario('hover'), 'x', tmp_path)


def test_trajectories_are_smooth_and_consistent():
    """Velocity and acceleration are the derivatives of position (finite differences) and start at rest."""
    for kind in ('line', 'helix', 'figure8', 'square'):
        tr = make_trajectory(kind)
        h = 1e-4
        r = tr.preview(0.0, 200001, h)
        assert np.abs(r.vel[0]).max() < 1e-12 and np.abs(r.acc[0]).max() < 1e-12
        dv = np.gradient(r.pos, h, axis=0)
        da = np.gradient(r.vel, h, axis=0)
        assert np.abs(dv - r.vel)[1:-1].max() < 1e-4, kind
        assert np.abs(da - r.acc)[1:-1].max() < 2e-3, kind
    with pytest.raises(ValueError, match="unknown trajectory 'circle'"):
        make_trajectory('circle')


def test_run_closed_loop_with_a_constant_disturbance_offsets_dsmc():
    # no integral action: a constant 0.2 N push leaves a steady offset F / (m sigma lambda)
    r = run_closed_loop(DSMC(P, 0.01, tuned('dsmc')), make_trajectory('hover'), 15.0,
                        disturbance=lambda k, t: {'force': (0.2, 0, 0)})
    c = DSMC(P, 0.01, tuned('dsmc'))
    k_eff = c.sigma[0] * c.lam[0]
    # in the boundary layer the pseudo-sign adds mu/eta to sigma
    k_eff_bl = (c.sigma[0] + c.mu[0] / c.eta) * c.lam[0]
    offset = r.x[-1, 0]
    assert 0.2 / (P.m * k_eff_bl) * 0.9 < offset < 0.2 / (P.m * k_eff) * 1.1


def test_recorded_wind_replays_the_samples_at_their_steps():
    """``wind: {from_bag}``: step k gives the sample stamped k dt (ns), bit for bit; a step with no
    sample is calm; restart() starts again from step 0; the samples are not shared with callers."""
    dt = 0.01
    t_ns = [0, 10_000_000, 30_000_000, 40_000_000]          # step 2 (20 ms) was lost
    vals = [[1.0, -2.0, 0.5, 0.01, -0.02, 0.03], [1.5, -2.5, 0.25, 0.0, 0.1, -0.1],
            [0.125, 3.0, -1.0, 0.2, 0.0, 0.05], [2.0, 0.0, 0.0, 0.0, 0.0, 1.0]]
    rw = RecordedWind(t_ns, np.array(vals).ravel(), dt, source='run/bag')
    assert rw.source == 'run/bag' and rw.dt_ns == 10_000_000 and rw.k == 0
    got = [rw.step() for _ in range(6)]
    assert rw.k == 6
    for k, want in enumerate([vals[0], vals[1], [0.0] * 6, vals[2], vals[3], [0.0] * 6]):
        assert got[k].shape == (6,) and got[k].tolist() == want, k
    assert rw.at_ns(30_000_000).tolist() == vals[2] and rw.at_ns(30_000_001).tolist() == [0.0] * 6
    rw.at_ns(0)[:] = 99.0                                     # a copy: the recording is unchanged
    assert rw.at_ns(0).tolist() == vals[0]
    again = rw.restart()
    assert again is not rw and again.k == 0 and again.source == 'run/bag' and again.dt_ns == rw.dt_ns
    assert [again.step().tolist() for _ in range(2)] == vals[:2]
    assert rw.k == 6                                          # the original keeps its place
    # the step in ns is rounded, not truncated: 1.001 s * 1e9 is 1000999999.9999999 in binary
    odd = RecordedWind([0, 1_001_000_000], [vals[3], vals[1]], 1.001)
    assert odd.dt_ns == 1_001_000_000 and odd.step().tolist() == vals[3] and odd.step().tolist() == vals[1]
    assert odd.restart().dt_ns == 1_001_000_000 and odd.source == ''
    with pytest.raises(ValueError):
        RecordedWind([0, 10_000_000], [1.0] * 6, dt)          # two stamps, one sample


def test_vector_check_of_the_scenario_keys():
    """``_vec`` turns YAML lists into float arrays and refuses anything else with one line."""
    out = _vec('wind.force_gain', [1, 2, 3])
    assert out.dtype == float and out.tolist() == [1.0, 2.0, 3.0]
    assert _vec('uncertainty.du', [-1, 0, 0.5, 2], n=4, nonneg=False).tolist() == [-1.0, 0.0, 0.5, 2.0]
    for bad, kw in (([None, 0.1, 0.1], {}), ([0.1, 0.1], {}), ([0.1, -0.1, 0.1], {}), ([0.1, math.inf, 0.1], {}),
                    (['a', 0.1, 0.1], {}), (0.5, {}), ({'x': 1}, {})):
        with pytest.raises(ValueError, match='needs 3 finite'):
            _vec('wind.force_gain', bad, **kw)
    with pytest.raises(ValueError, match="'mass' needs 1 finite non-negative values"):
        _vec('mass', ['heavy'], n=1)                        # one value: not numbers is still one line
    with pytest.raises(ValueError, match=r"got \['a', 0.1, 0.1\]$"):
        _vec('wind.force_gain', ['a', 0.1, 0.1])

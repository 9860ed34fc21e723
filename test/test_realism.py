"""Flight as it is (docs/realism.md): the actuators' lag, slew limit and delay against their analytic
solutions, the sensors' noise and bias statistics, the EKF's Jacobian and its consistency (NEES
over 50 seeds), the profiles, and the ideal profile's loop being the paper's loop bit for bit."""
import math

import numpy as np
import pytest
from scipy.stats import chi2

from quad_psmc.controllers import make_controller
from quad_psmc.core.actuators import ActuatorParams, RotorActuators, make_actuators
from quad_psmc.core.estimator import (DIVERGE_STEPS, Ekf, EstimatorDiverged, EstimatorParams, dynamics_jacobian,
                                      euler_difference, odom_paper_state, odom_values, state_error)
from quad_psmc.core.model import Plant, QuadParams, derivative, paper_to_plant, rk4
from quad_psmc.core.realism import IDEAL, RealismProfile
from quad_psmc.core.sensors import Channel, Measurement, MotionCaptureGyro, SensorParams
from quad_psmc.core.simulation import run_closed_loop
from quad_psmc.core.trajectories import make_trajectory
from quad_psmc.io.config import ConfigError, gain_set, rescue_dsmc_gains
from quad_psmc.io.realism import load_profile, profile_names, resolve_realism
from quad_psmc.io.scenario import load_scenario, uses_seed

P = QuadParams()
DT = 0.01


# --- actuators ---------------------------------------------------------------------------------------
def test_rotor_lag_follows_the_analytic_step_response_per_rotor():
    tau = 0.025
    act = RotorActuators(P, DT, ActuatorParams(motor_tau_s=tau))
    w0 = act.speeds.copy()
    u = np.array([1.3 * P.hover_thrust, 0.02, -0.03, 0.004])      # a different target for each rotor
    target = act.mixer.rotor_speeds(u)
    assert np.min(np.abs(target - w0)) > 10 and len(set(np.round(target, 6))) == 4
    t_grid = np.linspace(0.0, DT, 20001)
    for k in range(1, 31):
        applied = act.step(u)
        w_exact = target + (w0 - target) * math.exp(-k * DT / tau)   # w(t) = c + (w0 - c) e^(-t/tau)
        assert np.max(np.abs(act.speeds - w_exact)) < 1e-6
        # the held wrench is M times each rotor's mean w^2 over the period (trapezoid of the exact w(t))
        w_prev = target + (w0 - target) * math.exp(-(k - 1) * DT / tau)
        w_t = target[None, :] + (w_prev - target)[None, :] * np.exp(-t_grid[:, None] / tau)
        mean_sq = np.trapezoid(w_t**2, t_grid, axis=0) / DT
        assert np.max(np.abs(applied - act.mixer.M @ mean_sq)) < 1e-9 * max(1.0, np.max(np.abs(applied)))


def test_a_larger_time_constant_lags_more():
    u = np.array([1.5 * P.hover_thrust, 0.0, 0.0, 0.0])
    thrust = {}
    for tau in (0.0125, 0.025, 0.05):
        act = RotorActuators(P, DT, ActuatorParams(motor_tau_s=tau))
        thrust[tau] = [act.step(u)[0] for _ in range(5)]
    assert thrust[0.0125][0] > thrust[0.025][0] > thrust[0.05][0] > P.hover_thrust
    # after 63 % of tau the step's first-order response has covered 1 - 1/e of the way, per rotor
    act = RotorActuators(P, 0.025 / 4, ActuatorParams(motor_tau_s=0.025))
    w0, target = act.speeds.copy(), act.mixer.rotor_speeds(u)
    for _ in range(4):
        act.step(u)
    assert np.allclose((act.speeds - w0) / (target - w0), 1 - math.exp(-1), atol=1e-12)


def test_slew_limit_ramps_the_rotor_speed_at_the_limit():
    slew = 1000.0                   # rad/s^2: 10 rad/s per period
    act = RotorActuators(P, DT, ActuatorParams(motor_slew_rps2=slew))
    w0 = act.speeds.copy()
    u = np.array([1.6 * P.hover_thrust, 0.0, 0.0, 0.0])
    target = act.mixer.rotor_speeds(u)
    steps_to_go = int((target[0] - w0[0]) // (slew * DT))
    assert steps_to_go >= 3
    for k in range(1, steps_to_go + 1):
        applied = act.step(u)
        assert np.allclose(act.speeds, w0 + k * slew * DT, rtol=0, atol=1e-9)
        lo, hi = w0 + (k - 1) * slew * DT, w0 + k * slew * DT   # ramp: mean of w^2 over the period
        assert np.allclose(applied, act.mixer.M @ ((lo**2 + lo * hi + hi**2) / 3), rtol=1e-12)
    act.step(u)
    assert np.allclose(act.speeds, target, atol=1e-9)   # then it holds the target (no overshoot)


@pytest.mark.parametrize('tau', [0.0, 0.025])
@pytest.mark.parametrize('n', [1, 3])
def test_delay_shifts_the_applied_input_by_exactly_n_steps(n, tau):
    rng = np.random.default_rng(7)
    cmds = [np.array([P.hover_thrust * (1 + 0.3 * rng.standard_normal()), *(0.05 * rng.standard_normal(2)),
                      0.005 * rng.standard_normal()]) for _ in range(40)]
    plain = RotorActuators(P, DT, ActuatorParams(motor_tau_s=tau))
    late = RotorActuators(P, DT, ActuatorParams(motor_tau_s=tau, cmd_delay_steps=n))
    a0 = [plain.step(u) for u in cmds]
    an = [late.step(u) for u in cmds]
    hover = RotorActuators(P, DT, ActuatorParams(motor_tau_s=tau)).step(plain.hover)
    for k in range(n):
        assert np.array_equal(an[k], hover)            # before the first command arrives: hover
    for k in range(n, len(cmds)):
        assert np.array_equal(an[k], a0[k - n]), k     # bit for bit, N steps later


def test_the_ideal_actuators_are_the_plain_mixer_bit_for_bit():
    assert make_actuators(P, DT, ActuatorParams()) is None and IDEAL.make_actuators(P, DT) is None
    delay_only = RotorActuators(P, DT, ActuatorParams(cmd_delay_steps=0, motor_tau_s=0.0))
    rng = np.random.default_rng(3)
    plant, ref = Plant(P, DT, 5), Plant(P, DT, 5)
    for _ in range(50):
        u = np.array([P.hover_thrust * (1 + 0.5 * rng.standard_normal()), *(0.2 * rng.standard_normal(3))])
        du = 0.05 * rng.standard_normal(4)
        a = plant.step(u, input_disturbance=du)
        # the paper's plant step written out: mixer of u + du, the wrench held over RK4 substeps
        w = ref.mixer.apply(u + du)
        ref.s = rk4(derivative(float(w[0]), tuple(float(v) for v in w[1:]), P), ref.s, DT / 5, 5)
        assert np.array_equal(a, w) and plant.s == ref.s
        assert np.array_equal(delay_only.step(u + du), w)


def test_bad_actuator_values_get_one_line_errors():
    for bad, text in (({'motor_tau_s': -0.01}, 'motor_tau_s'), ({'motor_slew_rps2': 0}, 'motor_slew_rps2'),
                      ({'cmd_delay_steps': 1.5}, 'whole number'), ({'lag': 1}, "unknown key 'lag'")):
        with pytest.raises(ValueError, match=text):
            ActuatorParams.from_dict(bad)


# --- sensors -----------------------------------------------------------------------------------------
S_TRUE = (1.0, -2.0, 3.0, 0.4, -0.5, 0.6, 0.1, -0.2, 0.3, 0.7, -0.8, 0.9)   # plant state


def _truth_vector(s):
    return np.array([s[0], s[1], s[2], s[6], s[7], s[8], s[3], s[4], s[5], s[9], s[10], s[11]])


def _measured(m):
    from quad_psmc.core.model import euler_from_quaternion
    return np.array([*m.pose[:3], *euler_from_quaternion(*m.pose[3:]), *m.twist])


def test_sensor_noise_has_the_given_std_and_is_white():
    params = SensorParams(position=Channel(0.003), attitude=Channel(0.002), velocity=Channel(0.03),
                          rate=Channel(0.004))
    sensor = MotionCaptureGyro(params, DT, seed=11)
    n = 20000
    err = np.array([_measured(sensor.measure(S_TRUE)) for _ in range(n)]) - _truth_vector(S_TRUE)
    std = params.vector('std')
    assert np.all(np.abs(err.var(axis=0) / std**2 - 1) < 0.05)       # variance within 5 %
    assert np.all(np.abs(err.mean(axis=0)) < 4 * std / math.sqrt(n))  # no bias
    e = err - err.mean(axis=0)
    lag1 = (e[1:] * e[:-1]).sum(axis=0) / (e * e).sum(axis=0)
    assert np.all(np.abs(lag1) < 4 / math.sqrt(n))                   # white: lag-1 autocorrelation ~ 0
    c = np.corrcoef(e.T)
    assert np.max(np.abs(c - np.eye(12))) < 4 / math.sqrt(n)          # axes independent
    other = MotionCaptureGyro(params, DT, seed=12)
    assert not np.allclose(_measured(other.measure(S_TRUE)), _measured(MotionCaptureGyro(params, DT, 11)
                                                                         .measure(S_TRUE)))


def test_bias_random_walk_grows_as_walk_squared_times_time():
    walk, b0 = 0.02, 0.01
    params = SensorParams(position=Channel(0, 0, walk), rate=Channel(0, b0, walk))
    seeds, steps = 200, 200
    bias = np.empty((seeds, steps + 1, 12))
    for i in range(seeds):
        sensor = MotionCaptureGyro(params, DT, seed=1000 + i)
        for k in range(steps + 1):
            bias[i, k] = _measured(sensor.measure(S_TRUE)) - _truth_vector(S_TRUE)
    cols = [0, 1, 2, 9, 10, 11]
    assert abs(bias[:, 0, 9:12].var() / b0**2 - 1) < 0.15          # turn-on bias, drawn once
    assert np.all(bias[:, 0, 0:3] == 0)
    for k in (25, 50, 100, 200):                                      # Var(b_k - b_0) = walk^2 k dt
        growth = (bias[:, k, cols] - bias[:, 0, cols]).var(axis=0).mean()
        assert abs(growth / (walk**2 * k * DT) - 1) < 0.15, (k, growth)
    inc = np.diff(bias[:, :, cols], axis=1).reshape(-1, 6)
    assert abs(np.corrcoef(inc[:-1, 0], inc[1:, 0])[0, 1]) < 0.03     # independent increments


def test_latency_delays_the_messages_by_whole_steps():
    params = SensorParams(position=Channel(0.01), rate=Channel(0.01, 0.01, 0.01), latency_steps=3)
    late, now = MotionCaptureGyro(params, DT, 5), MotionCaptureGyro(
        SensorParams(position=Channel(0.01), rate=Channel(0.01, 0.01, 0.01)), DT, 5)
    states = [tuple(float(k) + v for v in S_TRUE) for k in range(20)]
    a = [late.measure(s) for s in states]
    b = [now.measure(s) for s in states]
    for k in range(20):
        assert a[k] == b[max(0, k - 3)] and a[k].step == max(0, k - 3)


# --- estimator ---------------------------------------------------------------------------------------
def test_dynamics_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(5):
        s = rng.normal(size=12) * np.r_[np.ones(6), 0.4, 0.4, 2.0, np.ones(3)]
        u = np.array([P.hover_thrust * 1.2, 0.01, -0.02, 0.003])
        f0 = derivative(float(u[0]), tuple(u[1:]), P)
        A = dynamics_jacobian(s, u, P)
        num = np.empty((12, 12))
        for j in range(12):
            h = 1e-6
            sp, sm = s.copy(), s.copy()
            sp[j] += h
            sm[j] -= h
            num[:, j] = (np.array(f0(sp)) - np.array(f0(sm))) / (2 * h)
        assert np.max(np.abs(A - num)) < 1e-6


def test_odometry_carries_the_pose_and_twist_blocks():
    rng = np.random.default_rng(4)
    x = rng.normal(size=15) * 0.3
    L = rng.normal(size=(15, 15))
    cov = L @ L.T
    v = odom_values(x, cov)
    assert len(v) == 85
    pose_cov, twist_cov = np.array(v[7:43]).reshape(6, 6), np.array(v[49:85]).reshape(6, 6)
    assert np.array_equal(pose_cov, cov[np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])])
    assert np.array_equal(twist_cov, cov[np.ix_([3, 4, 5, 9, 10, 11], [3, 4, 5, 9, 10, 11])])
    paper = odom_paper_state(v)
    plant = paper_to_plant(paper)
    assert np.allclose(plant, x[:12], atol=1e-12)


SIGMA_A, SIGMA_ALPHA = 0.5, 2.0   # the truth's random acceleration, as the filter assumes


def _nees_runs(kind: str, latency: int, seeds: int, steps: int, assumed: float = 1.0) -> np.ndarray:
    """Per seed and step, the 12-state NEES of the EKF flying ``kind`` with realistic actuators and
    sensors, the truth driven by random accelerations; the filter assumes ``assumed`` times their
    standard deviations (1: exactly the truth's)."""
    prof = load_profile({'base': 'realistic', 'sensors': {'latency_steps': latency},
                         'estimator': {'accel_std': assumed * SIGMA_A, 'ang_accel_std': assumed * SIGMA_ALPHA}})
    traj = make_trajectory(kind) if kind == 'hover' else make_trajectory(kind, radius=1.0, period=8.0,
                                                                         t_ramp=1.0)
    out = np.empty((seeds, steps))
    gains = gain_set('hand', 'ibc')
    for i in range(seeds):
        rng = np.random.default_rng(500 + i)
        plant = Plant(P, DT, 5, actuators=prof.make_actuators(P, DT))
        sensors, ekf = prof.make_sensors(DT, seed=i), prof.make_estimator(P, DT, 5)
        ctrl = make_controller('ibc', P, DT, gains)
        for k in range(steps):
            est = ekf.step(sensors.measure(plant.s))
            out[i, k] = float(np.dot(e := state_error(est.x, plant.s), np.linalg.solve(est.P[:12, :12], e)))
            u = ctrl.compute(plant.measured_state, traj.preview(k * DT, ctrl.horizon + 1, DT)).u
            ekf.command(u)
            plant.step(u, force=P.m * SIGMA_A * rng.standard_normal(3),
                       torque=P.inertia * SIGMA_ALPHA * rng.standard_normal(3))
    return out


@pytest.mark.parametrize('kind,latency', [('hover', 0), ('helix', 2)])
def test_ekf_nees_is_inside_its_95_percent_band_over_50_seeds(kind, latency):
    seeds, steps = 50, 120
    nees = _nees_runs(kind, latency, seeds, steps)
    lo, hi = chi2.ppf([0.025, 0.975], seeds * 12) / seeds
    avg = nees.mean(axis=0)                  # per step, over the seeds: N * avg ~ chi2(12 N)
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert inside >= 0.9, (inside, avg.min(), avg.max())
    assert abs(avg.mean() / 12 - 1) < 0.05


def test_an_overconfident_filter_fails_the_same_check():
    """The check above can fail: the same runs with a filter that assumes 4x less process noise."""
    nees = _nees_runs('hover', 0, 10, 120, assumed=0.25)
    assert nees.mean() > 1.3 * 12


def test_an_attitude_in_its_other_euler_form_is_the_same_attitude():
    """A vehicle that flips: the estimate, integrated through pitch +/-pi/2, sits on the other Euler
    form of the attitude the sensors report. Its innovation is what the rotations differ by, and the
    estimate is not lost (before, the plain difference of the angles, 2.4 rad in a case-1 flight
    of NMPC under the realistic profile, faulted such runs as a diverged estimate)."""
    from quad_psmc.core.model import quaternion_from_euler, rotation_zyx
    a = np.array([0.3, 1.2, -0.4])
    b = np.array([a[0] + math.pi, math.pi - a[1], a[2] - math.pi])      # the same rotation
    assert np.allclose(rotation_zyx(*a), rotation_zyx(*b))
    assert np.allclose(euler_difference(a, b), 0, atol=1e-12) and np.allclose(euler_difference(b, a), 0, atol=1e-12)
    assert euler_difference(a + [0.01, -0.02, 0.03], a) == pytest.approx([0.01, -0.02, 0.03])
    assert euler_difference([3.1, 0, 0], [-3.1, 0, 0]) == pytest.approx([6.2 - 2 * math.pi, 0, 0])   # wrapped
    assert np.allclose(state_error(np.r_[np.zeros(6), b, np.zeros(6)], np.r_[np.zeros(6), a, np.zeros(3)]), 0,
                       atol=1e-12)
    d = np.array([0.01, -0.02, 0.03])
    truth = np.r_[np.zeros(6), a + d, np.zeros(3)]
    assert state_error(np.r_[np.zeros(6), a, np.zeros(6)], truth)[6:9] == pytest.approx(-d)
    # against the estimate's other form: the same error, in that form's angles (roll, yaw flip sign)
    assert state_error(np.r_[np.zeros(6), b, np.zeros(6)], truth)[6:9] == pytest.approx([-d[0], d[1], -d[2]])
    prof = load_profile('realistic')
    ekf = prof.make_estimator(P, DT, 5)
    q = quaternion_from_euler(*a)
    pose = (0.0, 0.0, 1.0, *q)
    ekf.step(Measurement(pose, (0.0,) * 6, 0))
    ekf.x[6:9] = b                          # the estimate on the other form
    for k in range(1, 2 * DIVERGE_STEPS):
        ekf.command(np.array([P.hover_thrust, 0, 0, 0]))
        ekf.step(Measurement(pose, (0.0,) * 6, k))
    assert ekf.outliers == 0
    assert np.allclose(rotation_zyx(*ekf.x[6:9]), rotation_zyx(*a), atol=0.05)


def test_a_diverging_estimate_raises_a_one_line_reason():
    prof = load_profile('realistic')
    sensors, ekf = prof.make_sensors(DT, seed=1), prof.make_estimator(P, DT, 5)
    plant = Plant(P, DT, 5)
    for _ in range(5):
        ekf.step(sensors.measure(plant.s))
        ekf.command(plant.mixer.apply(np.array([P.hover_thrust, 0, 0, 0])))
    jumped = list(plant.s)
    jumped[0] += 1.0                 # the motion capture jumps 1 m: the estimate follows it, not lost
    for _ in range(20):
        ekf.step(sensors.measure(tuple(jumped)))
        ekf.command(np.array([P.hover_thrust, 0, 0, 0]))
    with pytest.raises(EstimatorDiverged) as exc:
        for _ in range(30):          # then runs away at 100 m/s: no vehicle moves so
            jumped[0] += 1.0
            ekf.step(sensors.measure(tuple(jumped)))
            ekf.command(np.array([P.hover_thrust, 0, 0, 0]))
    text = str(exc.value)
    assert '\n' not in text and 'estimator diverged at t=' in text and 'limits 0.5 m, 0.5 rad' in text
    assert 0.25 < ekf.k * DT < 0.55            # within the 30 steps of the run-away, not at the jump
    with pytest.raises(ValueError, match='positive std'):
        Ekf(P, DT, 5, SensorParams(), EstimatorParams())


# --- profiles and the loop ---------------------------------------------------------------------------
def test_profiles_load_with_one_line_errors():
    assert {'ideal', 'realistic'} <= set(profile_names())
    assert load_profile('ideal').ideal and load_profile('ideal') == RealismProfile(name='ideal',
                                                                                description=load_profile(
                                                                                    'ideal').description)
    r = load_profile('realistic')
    assert r.actuators.motor_tau_s == 0.025 and r.actuators.cmd_delay_steps == 1 and r.state_source == 'estimate'
    assert not r.ideal and r.sensors.rate.bias_walk > 0
    custom = resolve_realism({'base': 'realistic', 'actuators': {'cmd_delay_steps': 2}})
    assert custom['actuators'] == {**r.actuators.as_dict(), 'cmd_delay_steps': 2} and custom['name'] == 'realistic+'
    assert resolve_realism(r.as_dict()) == r.as_dict()                # a resolved profile reads back as itself
    for spec, text in (('nope', "unknown realism profile 'nope'; available: "),
                       ({'state_source': 'estimate'}, "needs an estimator"),
                       ({'sensors': {'gps': {}}}, "unknown key 'gps'"),
                       ({'actuators': {'motor_tau_s': 'x'}}, 'expected a number'),
                       ({'estimator': {'accel_std': 1.0}}, 'needs sensors'), (3, 'a profile name or a mapping')):
        with pytest.raises(ConfigError, match=text) as exc:
            resolve_realism(spec)
        assert '\n' not in str(exc.value)


def test_scenario_key_realism_and_seed_dependence(tmp_path):
    f = tmp_path / 's.yaml'
    f.write_text('duration: 1.0\ntrajectory: {kind: hover}\nrealism: realistic\n')
    s = load_scenario(str(f))
    assert s['realism'] == load_profile('realistic').as_dict() and uses_seed(s)
    f.write_text('duration: 1.0\ntrajectory: {kind: hover}\nrealism: {base: ideal, actuators: {motor_tau_s: 0.02}}\n')
    s = load_scenario(str(f))
    assert s['realism']['actuators']['motor_tau_s'] == 0.02 and not uses_seed(s)
    f.write_text('duration: 1.0\ntrajectory: {kind: hover}\nrealism: {sensors: {rate: {std: -1}}}\n')
    with pytest.raises(ConfigError, match=r's.yaml: realism: sensors.rate.std must be'):
        load_scenario(str(f))


def test_the_ideal_profile_loop_is_the_papers_loop_bit_for_bit():
    traj = make_trajectory('helix', radius=1.0, period=8.0, t_ramp=1.0)
    runs = []
    for realism in (None, load_profile('ideal')):
        ctrl = make_controller('dsmc', P, DT, gain_set('tuned', 'dsmc'))
        runs.append(run_closed_loop(ctrl, traj, 2.0, P, dt=DT, substeps=5, realism=realism, seed=4,
                                    rescue=make_controller('dsmc', P, DT, rescue_dsmc_gains())))
    a, b = runs
    for key in ('x', 'u_cmd', 'u_applied', 'att_ref'):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert a.odom is None and b.odom is None and a.sensor_pose is None


def test_realistic_loop_lags_flies_on_the_estimate_and_is_seeded():
    traj = make_trajectory('helix', radius=1.0, period=8.0, t_ramp=1.0)
    prof = load_profile('realistic')
    runs = {}
    for seed in (1, 1, 2):
        ctrl = make_controller('ibc', P, DT, gain_set('tuned', 'ibc'))
        runs.setdefault(seed, []).append(run_closed_loop(ctrl, traj, 2.0, P, dt=DT, substeps=5, realism=prof,
                                                         seed=seed))
    a, b = runs[1]
    assert np.array_equal(a.u_cmd, b.u_cmd) and np.array_equal(a.odom, b.odom)     # same seed, same run
    assert not np.array_equal(a.u_cmd, runs[2][0].u_cmd)
    n = len(a.t)
    assert a.odom.shape == (n, 85) and a.sensor_pose.shape == (n, 7) and a.twist.shape == (n, 6)
    # the controller flew on the estimate: its first command is the law's answer to the odometry
    ctrl = make_controller('ibc', P, DT, gain_set('tuned', 'ibc'))
    u0 = ctrl.compute(odom_paper_state(a.odom[0]), traj.preview(0.0, ctrl.horizon + 1, DT)).u
    assert np.allclose(u0, a.u_cmd[0], rtol=0, atol=1e-12)
    # the applied wrench lags the command: one step of delay, then the rotors' 25 ms lag
    assert np.allclose(a.u_applied[0], [P.hover_thrust, 0, 0, 0], atol=1e-9)
    step_T = a.u_cmd[:-1, 0] - a.u_applied[1:, 0]
    assert np.max(np.abs(a.u_applied[1:, 0] - a.u_cmd[:-1, 0])) > 0 and np.std(step_T) > 0


# --- the guards on the estimate, campaigns under a profile -------------------------------------------
def _campaign_task(tmp_path, scenario, mode, gain_set_name='tuned', realism='realistic', duration=None):
    from quad_psmc.campaign.engine import Campaign, Options
    from quad_psmc.campaign.spec import build_plan
    overrides = {'realism': realism, **({'duration': duration} if duration else {})}
    plan = build_plan([scenario], [mode], [gain_set_name], [1], overrides)
    return Campaign(plan, tmp_path / 'c', Options()).task(plan.specs[0])


def test_rescue_flies_when_the_estimate_leaves_the_ocp_domain():
    from quad_psmc.io.inproc import run_in_process
    s = load_scenario('case1_figure8')
    s['realism'] = resolve_realism('realistic')
    sim = run_in_process(s, 'psmc', 'paper', duration=1.5)   # Table 2's PSMC tumbles on case 1's start
    assert sim.rescues >= 10 and np.all(np.isfinite(sim.u_cmd))
    assert sim.odom is not None and len(sim.odom) == len(sim.t)


def test_safe_hold_on_a_non_finite_reference_with_the_estimate():
    class Broken:
        def __init__(self, traj):
            self.traj = traj

        def preview(self, t, n, dt):
            ref = self.traj.preview(t, n, dt)
            if t >= 0.5:
                ref.pos[:] = np.nan
            return ref
    ctrl = make_controller('ibc', P, DT, gain_set('tuned', 'ibc'))
    sim = run_closed_loop(ctrl, Broken(make_trajectory('hover')), 1.0, P, dt=DT, substeps=5,
                          realism=load_profile('realistic'), seed=2)
    assert sim.safe_hold[50:].all() and not sim.safe_hold[:50].any()
    assert np.allclose(sim.u_cmd[50:], [P.hover_thrust, 0, 0, 0])       # the hover command, held
    assert np.all(np.isfinite(sim.odom))                                  # the estimate carries on


def test_campaign_runs_under_a_profile_diverge_and_fault_with_one_line(tmp_path):
    from quad_psmc.campaign.runner import run_task
    task = _campaign_task(tmp_path, 'helix', 'dsmc', duration=6.0)
    assert task.scenario['realism']['name'] == 'realistic'
    res = run_task(task)    # the tuned DSMC does not survive 25 ms of rotor lag plus a step of delay
    assert res['status'] == 'diverged' and res['reason'].startswith('position error')
    m = res['metrics']
    assert m['realism'] == 'realistic' and 0 < m['estimator']['position_error_rms_m'] < 1
    assert len(m['chatter_share']) == 4 and all(0 < c < 1 for c in m['chatter_share'])
    # an estimate that diverges (a motion capture whose position drifts 50 m per sqrt(s), unmodelled)
    walk = {'base': 'realistic', 'sensors': {'position': {'std': 0.0035, 'bias_walk': 50.0}}}
    bad = _campaign_task(tmp_path / 'b', 'helix', 'ibc', duration=2.0, realism=walk)
    res = run_task(bad)
    assert res['status'] == 'fault' and res['reason'].startswith('EstimatorDiverged: estimator diverged at t=')
    assert '\n' not in res['reason']


def test_nees_metrics_from_the_run_arrays():
    from quad_psmc.analysis.analyze import metrics_from_record
    from quad_psmc.io.record import record_from_sim
    s = load_scenario('helix')
    s['realism'] = resolve_realism('realistic')
    s['duration'] = 2.0
    from quad_psmc.io.inproc import run_in_process
    sim = run_in_process(s, 'ibc')
    m = metrics_from_record(record_from_sim(sim, s, {'mode': 'ibc'}, 1.0, None), params=P)
    est = m['estimator']
    # by hand: the odometry's pose against the true pose (both through their quaternions), wrapped
    from quad_psmc.core.model import euler_from_quaternion, quaternion_from_euler
    o = sim.odom
    true_eul = np.array([euler_from_quaternion(*quaternion_from_euler(*a)) for a in sim.x[:, [6, 8, 10]]])
    est_eul = np.array([euler_from_quaternion(*q) for q in o[:, 3:7]])
    err = np.column_stack([o[:, 0:3] - sim.x[:, [0, 2, 4]], (est_eul - true_eul + np.pi) % (2 * np.pi) - np.pi])
    cov = o[:, 7:43].reshape(-1, 6, 6)
    by_hand = np.array([e @ np.linalg.inv(c) @ e for e, c in zip(err, cov)])
    assert est['pose_mean'] == pytest.approx(by_hand.mean(), rel=1e-9)
    assert est['pose_in_band'] == pytest.approx(np.mean((by_hand > 1.2373) & (by_hand < 14.449)), abs=1e-12)
    assert est['position_error_rms_m'] == pytest.approx(np.sqrt(np.mean(np.sum(err[:, :3]**2, axis=1))), rel=1e-9)
    assert 3.0 < est['pose_mean'] < 12.0 and 3.0 < est['twist_mean'] < 12.0 and est['dof'] == 6

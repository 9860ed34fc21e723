"""The truth model, the controllers' model, the mixer, the disturbances and the trajectories, each
against an independent formulation written here: rotation matrices built from
elementary rotations, Newton-Euler with ``np.cross``, the Euler-rate matrix W checked against a
finite difference of R, rotor wrenches from the rotor positions, ``solve_ivp`` for the
integration, finite differences for the trajectories' derivatives. None of the expected values
below is computed with a helper of the code under test.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from quad_psmc.core.disturbances import UncertaintySchedule, WindCoupling
from quad_psmc.core.model import (Plant, QuadParams, RotorMixer, body_to_euler_rates, controller_model,
                             euler_from_quaternion, euler_rates_to_body, measured_paper_state, paper_to_plant,
                             plant_derivative, plant_to_paper, quaternion_from_euler, rk4_step, rotation_zyx,
                             wrap_angle)
from quad_psmc.core.trajectories import make_trajectory

P = QuadParams()
EZ = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------------------------
# the independent formulation
# --------------------------------------------------------------------------------------------
def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def R_zyx(phi, theta, psi):
    """Body to world for ZYX Euler angles: yaw about z, then pitch about the new y, then roll."""
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def vee(S):
    """The vector of a skew-symmetric matrix (S = [w]x)."""
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def body_rates_by_finite_difference(eta, eta_dot, eps=1e-6):
    """Omega from R^T dR/dt, dR/dt by a central difference of R along eta_dot."""
    eta, eta_dot = np.asarray(eta, float), np.asarray(eta_dot, float)
    Rdot = (R_zyx(*(eta + eps * eta_dot)) - R_zyx(*(eta - eps * eta_dot))) / (2 * eps)
    return vee(R_zyx(*eta).T @ Rdot)


def W_matrix(phi, theta):
    """model.md §2: Omega = W eta_dot (checked against the finite difference of R below)."""
    return np.array([[1, 0, -math.sin(theta)],
                     [0, math.cos(phi), math.sin(phi) * math.cos(theta)],
                     [0, -math.sin(phi), math.cos(phi) * math.cos(theta)]])


def newton_euler(s, T, tau, p=P, force=(0, 0, 0), torque=(0, 0, 0), mass=None, inertia=None):
    """Plant-state derivative from m a = R T e_z - m g e_z - K v + F and J w' = tau - w x J w."""
    s = np.asarray(s, float)
    v, eta, w = s[3:6], s[6:9], s[9:12]
    m = p.m if mass is None else mass
    J = np.diag([p.Ix, p.Iy, p.Iz] if inertia is None else inertia)
    K = np.diag([p.kx, p.ky, p.kz])
    a = (R_zyx(*eta) @ (T * EZ) - m * p.g * EZ - K @ v + np.asarray(force, float)) / m
    w_dot = np.linalg.solve(J, np.asarray(tau, float) + np.asarray(torque, float) - np.cross(w, J @ w))
    eta_dot = np.linalg.solve(W_matrix(eta[0], eta[1]), w)
    return np.concatenate([v, a, eta_dot, w_dot])


#: rotor i sits at ROTOR_XY[i] (arm l) and spins so that its drag torque about z is SPIN[i] d w^2
ROTOR_XY = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 1.0]])
SPIN = np.array([1.0, -1.0, 1.0, -1.0])


def rotor_wrench(w2, p=P):
    """[T, tau_x, tau_y, tau_z] of four rotors: thrust b w^2 up at r_i, torque r_i x F_i + drag."""
    T, tau = 0.0, np.zeros(3)
    for (x, y), spin, wi2 in zip(ROTOR_XY * p.l, SPIN, w2):
        F = np.array([0.0, 0.0, p.b * wi2])
        T += F[2]
        tau += np.cross([x, y, 0.0], F) + [0.0, 0.0, spin * p.d * wi2]
    return np.array([T, *tau])


def rotor_speeds_squared(u, p=P):
    """Invert rotor_wrench by hand: pairs (1, 3) and (2, 4) share the yaw torque."""
    T, tx, ty, tz = u
    base, yaw = T / (4 * p.b), tz / (4 * p.d)
    return np.array([base - ty / (2 * p.l * p.b) + yaw, base - tx / (2 * p.l * p.b) - yaw,
                     base + ty / (2 * p.l * p.b) + yaw, base + tx / (2 * p.l * p.b) - yaw])


def random_state(rng, theta_max=1.3):
    s = np.empty(12)
    s[0:3] = rng.normal(0, 3, 3)
    s[3:6] = rng.normal(0, 2, 3)
    s[6] = rng.uniform(-math.pi, math.pi)
    s[7] = rng.uniform(-theta_max, theta_max)
    s[8] = rng.uniform(-math.pi, math.pi)
    s[9:12] = rng.normal(0, 2, 3)
    return s


def integrate(s0, T, tau, duration, **kw):
    sol = solve_ivp(lambda t, s: newton_euler(s, T, tau, **kw), (0.0, duration), np.asarray(s0, float),
                    method='DOP853', rtol=1e-12, atol=1e-13)
    return sol.y[:, -1]


# --------------------------------------------------------------------------------------------
# rotation and attitude kinematics
# --------------------------------------------------------------------------------------------
def test_rotation_matrix_is_the_zyx_product():
    rng = np.random.default_rng(1)
    for _ in range(40):
        eta = rng.uniform(-math.pi, math.pi, 3)
        R = rotation_zyx(*eta)
        assert R == pytest.approx(R_zyx(*eta), abs=1e-14)
    # hand cases: yaw 90 deg turns body x to world y; pitch 90 deg turns body x to world -z
    assert rotation_zyx(0, 0, math.pi / 2) @ [1, 0, 0] == pytest.approx([0, 1, 0], abs=1e-15)
    assert rotation_zyx(0, math.pi / 2, 0) @ [1, 0, 0] == pytest.approx([0, 0, -1], abs=1e-15)
    assert rotation_zyx(math.pi / 2, 0, 0) @ [0, 1, 0] == pytest.approx([0, 0, 1], abs=1e-15)


def test_W_of_spec2_is_the_derivative_of_R():
    """Guards the reference itself: R^T dR/dt of a finite difference equals [W eta_dot]x."""
    rng = np.random.default_rng(2)
    for _ in range(30):
        eta, eta_dot = rng.uniform(-1.3, 1.3, 3), rng.normal(0, 2, 3)
        assert body_rates_by_finite_difference(eta, eta_dot) == pytest.approx(
            W_matrix(eta[0], eta[1]) @ eta_dot, abs=1e-8)


def test_euler_rate_maps_match_the_finite_difference_of_R():
    rng = np.random.default_rng(3)
    for _ in range(40):
        eta, eta_dot = rng.uniform(-1.3, 1.3, 3), rng.normal(0, 2, 3)
        om = body_rates_by_finite_difference(eta, eta_dot)
        assert euler_rates_to_body(eta[0], eta[1], eta_dot) == pytest.approx(om, abs=1e-8)
        assert body_to_euler_rates(eta[0], eta[1], om) == pytest.approx(eta_dot, abs=1e-7)


def test_quaternion_is_the_rotation_of_the_euler_angles():
    def quat_matrix(x, y, z, w):
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    rng = np.random.default_rng(4)
    for _ in range(40):
        eta = np.array([rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)])
        q = np.array(quaternion_from_euler(*eta))
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
        assert quat_matrix(*q) == pytest.approx(R_zyx(*eta), abs=1e-14)
        assert euler_from_quaternion(*q) == pytest.approx(tuple(eta), abs=1e-9)
        assert euler_from_quaternion(*(-q)) == pytest.approx(tuple(eta), abs=1e-9)   # same rotation
    # hand case: yaw 90 deg is (0, 0, sin 45, cos 45)
    assert quaternion_from_euler(0, 0, math.pi / 2) == pytest.approx((0, 0, math.sqrt(0.5), math.sqrt(0.5)))
    # past the pitch singularity the arcsine argument is clipped to [-1, 1], never NaN or an error
    assert euler_from_quaternion(0.0, math.sqrt(0.5) + 1e-12, 0.0, math.sqrt(0.5))[1] == pytest.approx(math.pi / 2)
    assert euler_from_quaternion(0.0, -math.sqrt(0.5) - 1e-12, 0.0, math.sqrt(0.5))[1] == pytest.approx(-math.pi / 2)


def test_wrap_angle_hand_values():
    assert wrap_angle(0.1) == pytest.approx(0.1)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    assert wrap_angle(-1.5 * math.pi) == pytest.approx(0.5 * math.pi)
    assert wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)


def test_state_layout_conversions_use_W():
    rng = np.random.default_rng(5)
    for _ in range(20):
        s = random_state(rng)
        x = plant_to_paper(s)
        assert x[[0, 2, 4]] == pytest.approx(s[0:3]) and x[[1, 3, 5]] == pytest.approx(s[3:6])
        assert x[[6, 8, 10]] == pytest.approx(s[6:9])
        assert x[[7, 9, 11]] == pytest.approx(np.linalg.solve(W_matrix(s[6], s[7]), s[9:12]), rel=1e-10, abs=1e-10)
        assert np.asarray(paper_to_plant(x)) == pytest.approx(s, rel=1e-10, abs=1e-10)



def test_measured_paper_state_from_pose_and_twist_messages():
    """What the controller builds from /quad/pose and /quad/twist (model.md §8.3): positions and
    world velocities in the paper's interleaved order, the angles of the quaternion, W^-1 Omega."""
    def quat_of(phi, theta, psi):         # half-angle product, written out (ZYX)
        cf, sf = math.cos(phi / 2), math.sin(phi / 2)
        ct, st = math.cos(theta / 2), math.sin(theta / 2)
        cp, sp = math.cos(psi / 2), math.sin(psi / 2)
        return (sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp,
                cf * ct * sp - sf * st * cp, cf * ct * cp + sf * st * sp)
    rng = np.random.default_rng(6)
    for _ in range(20):
        pos, vel, om = rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        eta = np.array([rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)])
        x = measured_paper_state(pos, quat_of(*eta), vel, om)
        assert x.shape == (12,)
        assert x[[0, 2, 4]] == pytest.approx(pos, abs=1e-15) and x[[1, 3, 5]] == pytest.approx(vel, abs=1e-15)
        assert x[[6, 8, 10]] == pytest.approx(eta, abs=1e-9)
        assert x[[7, 9, 11]] == pytest.approx(np.linalg.solve(W_matrix(eta[0], eta[1]), om), rel=1e-9, abs=1e-9)

# --------------------------------------------------------------------------------------------
# the plant derivative (model.md §2)
# --------------------------------------------------------------------------------------------
def test_plant_derivative_is_newton_euler_at_random_states():
    rng = np.random.default_rng(6)
    for _ in range(200):
        s = random_state(rng)
        T, tau = rng.uniform(0, 10), rng.normal(0, 0.3, 3)
        got = np.array(plant_derivative(tuple(s), T, tuple(tau), P))
        want = newton_euler(s, T, tau)
        assert got == pytest.approx(want, rel=1e-11, abs=1e-11)


def test_plant_derivative_with_disturbances_and_overrides():
    rng = np.random.default_rng(7)
    for _ in range(100):
        s = random_state(rng)
        T, tau = rng.uniform(0, 10), rng.normal(0, 0.3, 3)
        F, Tw = rng.normal(0, 1, 3), rng.normal(0, 0.05, 3)
        mass, inertia = P.m * rng.uniform(0.5, 1.5), np.array([P.Ix, P.Iy, P.Iz]) * rng.uniform(0.5, 1.5, 3)
        got = np.array(plant_derivative(tuple(s), T, tuple(tau), P, tuple(F), tuple(Tw), mass, tuple(inertia)))
        want = newton_euler(s, T, tau, force=F, torque=Tw, mass=mass, inertia=inertia)
        assert got == pytest.approx(want, rel=1e-11, abs=1e-11)


def test_drag_opposes_the_velocity_on_every_axis():
    """Level, thrust = weight: the only force left is the drag -K v (model.md §2)."""
    for axis, k in enumerate((P.kx, P.ky, P.kz)):
        s = np.zeros(12)
        s[3 + axis] = 2.0
        d = plant_derivative(tuple(s), P.m * P.g, (0, 0, 0), P)
        expect = np.zeros(3)
        expect[axis] = -k * 2.0 / P.m
        assert np.array(d[3:6]) == pytest.approx(expect, rel=1e-12, abs=1e-15)


def test_euler_rate_terms_one_rate_at_a_time():
    """Each body rate alone, at phi = 0.4, theta = 0.3: the columns of W^-1 (solved, not typed)."""
    phi, theta = 0.4, 0.3
    Winv = np.linalg.inv(W_matrix(phi, theta))
    for j in range(3):
        s = np.zeros(12)
        s[6], s[7] = phi, theta
        s[9 + j] = 1.0
        d = plant_derivative(tuple(s), 0.0, (0, 0, 0), P)
        assert np.array(d[6:9]) == pytest.approx(Winv[:, j], abs=1e-14)


def test_rk4_step_is_fourth_order_on_a_linear_system():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    f = lambda s: tuple(A @ np.array(s))  # noqa: E731
    from scipy.linalg import expm
    s0 = (1.0, 0.0)
    errs = []
    for h in (0.1, 0.05):
        exact = expm(A * h) @ s0
        errs.append(np.abs(np.array(rk4_step(f, s0, h)) - exact).max())
    assert errs[0] < 1e-5
    assert errs[0] / errs[1] == pytest.approx(32, rel=0.1)    # local error O(h^5)
    # one hand step of s' = s: 1 + h + h^2/2 + h^3/6 + h^4/24
    h = 0.3
    assert rk4_step(lambda s: s, (1.0,), h)[0] == pytest.approx(1 + h + h**2 / 2 + h**3 / 6 + h**4 / 24, rel=1e-15)


def test_plant_step_integrates_the_applied_wrench():
    rng = np.random.default_rng(8)
    for _ in range(5):
        s0 = random_state(rng, theta_max=1.0)
        s0[9:12] = rng.normal(0, 0.5, 3)
        w = rng.uniform(80, 270, 4)
        u = rotor_wrench(w**2)
        plant = Plant(P, dt=0.01, substeps=10, state=s0)
        applied = plant.step(u)
        assert applied == pytest.approx(u, rel=1e-12)
        assert np.array(plant.s) == pytest.approx(integrate(s0, u[0], u[1:], 0.01), rel=1e-9, abs=1e-10)
        assert plant.k == 1 and plant.t == pytest.approx(0.01)


def test_plant_step_with_wind_mass_and_inertia():
    rng = np.random.default_rng(9)
    s0 = random_state(rng, theta_max=0.8)
    s0[9:12] = [0.3, -0.2, 0.5]
    u = rotor_wrench(np.array([200.0, 190.0, 210.0, 205.0])**2)
    F, Tw, m, J = (0.3, -0.2, 0.1), (0.01, -0.02, 0.003), 0.6, (4e-3, 4.1e-3, 8e-3)
    plant = Plant(P, dt=0.01, substeps=5, state=s0)
    plant.step(u, force=F, torque=Tw, mass=m, inertia=J)
    want = integrate(s0, u[0], u[1:], 0.01, force=F, torque=Tw, mass=m, inertia=J)
    assert np.array(plant.s) == pytest.approx(want, rel=1e-9, abs=1e-10)


def test_plant_clips_rotors_and_places_the_input_disturbance():
    s0 = np.zeros(12)
    u = np.array([P.m * P.g, 0.0, 0.0, 0.0])
    du = np.array([0.0, 0.0, 0.0, 0.05])
    w2 = np.clip(rotor_speeds_squared(u + du), P.w_min**2, P.w_max**2)
    assert w2.max() == P.w_max**2        # the hand case does clip: one pair wants > 280 rad/s
    before = rotor_wrench(w2)
    p1 = Plant(P, state=s0)
    assert p1.step(u, input_disturbance=du) == pytest.approx(before, rel=1e-12)
    p2 = Plant(P, state=s0)
    assert p2.step(u, input_disturbance=du, disturbance_after_mixer=True) == pytest.approx(u + du, rel=1e-12)
    assert p1.s[11] < p2.s[11]          # the clipped yaw torque spins the vehicle less
    assert np.array(p1.s) == pytest.approx(integrate(s0, before[0], before[1:], 0.01), rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match='substeps'):
        Plant(P, substeps=0)


def test_plant_time_bookkeeping():
    default = Plant(P)
    assert default.t == 0.0 and default.k == 0 and default.s == (0.0,) * 12
    assert default.dt / default.substeps == pytest.approx(1e-3)      # model.md §2: 1 ms RK4 substeps
    plant = Plant(P, dt=0.02, substeps=2)
    assert plant.t == 0.0
    for _ in range(7):
        plant.step([P.m * P.g, 0, 0, 0])
    assert plant.k == 7 and plant.t == 7 * 0.02
    x = np.zeros(12)
    x[[0, 7, 11]] = [1.0, 0.2, -0.1]
    plant.set_paper_state(x)
    assert plant.paper_state == pytest.approx(x, abs=1e-15)


# --------------------------------------------------------------------------------------------
# the controllers' model (model.md §3)
# --------------------------------------------------------------------------------------------
def test_controller_model_is_spec3():
    rng = np.random.default_rng(10)
    for _ in range(100):
        x = rng.normal(0, 1, 12)
        u = np.array([rng.uniform(0, 10), *rng.normal(0, 0.3, 3)])
        d = controller_model(x, u, P)
        v = x[[1, 3, 5]]
        acc = R_zyx(x[6], x[8], x[10]) @ (u[0] * EZ) / P.m - P.g * EZ - np.array([P.kx, P.ky, P.kz]) * v / P.m
        assert d[[0, 2, 4]] == pytest.approx(v) and d[[6, 8, 10]] == pytest.approx(x[[7, 9, 11]])
        assert d[[1, 3, 5]] == pytest.approx(acc, rel=1e-12, abs=1e-12)
        phid, thetad, psid = x[7], x[9], x[11]
        assert d[7] == pytest.approx((P.Iy - P.Iz) / P.Ix * thetad * psid + u[1] / P.Ix, rel=1e-12)
        assert d[9] == pytest.approx((P.Iz - P.Ix) / P.Iy * phid * psid + u[2] / P.Iy, rel=1e-12)
        assert d[11] == pytest.approx((P.Ix - P.Iy) / P.Iz * phid * thetad + u[3] / P.Iz, rel=1e-12)


# --------------------------------------------------------------------------------------------
# parameters and the rotor mixer (eq. 4, eq. 28)
# --------------------------------------------------------------------------------------------
def test_mixer_matrix_is_the_rotor_geometry():
    M = P.mixer
    for i in range(4):
        e = np.zeros(4)
        e[i] = 1.0
        assert M @ e == pytest.approx(rotor_wrench(e), rel=1e-15, abs=1e-20)
    assert P.inertia == pytest.approx([P.Ix, P.Iy, P.Iz])
    assert P.hover_thrust == pytest.approx(0.486 * 9.806)


def test_mixer_hand_cases_and_inverse():
    mix = RotorMixer(P)
    # four equal rotors: thrust only
    assert mix.apply(rotor_wrench(np.full(4, 150.0**2))) == pytest.approx([4 * P.b * 150.0**2, 0, 0, 0])
    assert mix.rotor_speeds([4 * P.b * 150.0**2, 0, 0, 0]) == pytest.approx(np.full(4, 150.0))
    # a roll torque speeds rotor 4 (+y arm) up and rotor 2 down
    w2 = rotor_speeds_squared([5.0, 0.1, 0.0, 0.0])
    assert mix.rotor_speeds([5.0, 0.1, 0.0, 0.0]) == pytest.approx(np.sqrt(w2), rel=1e-12)
    assert w2[3] > w2[0] > w2[1] and w2[0] == pytest.approx(w2[2])
    # the inverse of the hand inversion
    rng = np.random.default_rng(11)
    for _ in range(20):
        u = np.array([rng.uniform(2, 8), *rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.01, 0.01)])
        assert rotor_wrench(rotor_speeds_squared(u)) == pytest.approx(u, rel=1e-12, abs=1e-15)
        assert mix.apply(u) == pytest.approx(u, rel=1e-12, abs=1e-15)
        assert mix.rotor_speeds(u) == pytest.approx(np.sqrt(rotor_speeds_squared(u)), rel=1e-12)
    # beyond the envelope each rotor is clipped to [w_min, w_max], and the wrench follows
    for u in ([20.0, 0, 0, 0], [-1.0, 0, 0, 0], [P.m * P.g, 0.8, 0.0, 0.0], [P.m * P.g, 0.0, -0.9, 0.04]):
        w2 = np.clip(rotor_speeds_squared(u), P.w_min**2, P.w_max**2)
        assert mix.apply(u) == pytest.approx(rotor_wrench(w2), rel=1e-12, abs=1e-15)
        assert mix.rotor_speeds(u) == pytest.approx(np.sqrt(w2), rel=1e-12)


def test_mixer_clips_to_a_non_zero_minimum_speed():
    p = QuadParams(w_min=60.0, w_max=250.0)
    mix = RotorMixer(p)
    assert mix.params is p
    for u in ([0.3, 0, 0, 0], [4.0, 0.3, 0.0, 0.0], [4.0, 0.0, 0.0, -0.04], [30.0, 0, 0, 0]):
        w2 = np.clip(rotor_speeds_squared(u, p), 60.0**2, 250.0**2)
        assert mix.apply(u) == pytest.approx(rotor_wrench(w2, p), rel=1e-12, abs=1e-15)
        assert mix.rotor_speeds(u) == pytest.approx(np.sqrt(w2), rel=1e-12)
    assert mix.rotor_speeds([0.3, 0, 0, 0]) == pytest.approx(np.full(4, 60.0))


def test_input_bounds_from_the_rotor_limits():
    for p in (P, QuadParams(w_min=50.0, w_max=300.0)):
        lo2, hi2 = p.w_min**2, p.w_max**2
        assert p.u_max[0] == pytest.approx(rotor_wrench(np.full(4, hi2), p)[0])
        assert p.u_min[0] == pytest.approx(rotor_wrench(np.full(4, lo2), p)[0])
        # largest roll torque: rotor 4 at w_max, rotor 2 at w_min
        assert p.u_max[1] == pytest.approx(rotor_wrench([lo2, lo2, lo2, hi2], p)[1] - rotor_wrench(
            np.full(4, lo2), p)[1])
        assert p.u_max[2] == pytest.approx(rotor_wrench([lo2, lo2, hi2, lo2], p)[2] - rotor_wrench(
            np.full(4, lo2), p)[2])
        # largest yaw torque: rotors 1, 3 at w_max, 2, 4 at w_min
        assert p.u_max[3] == pytest.approx(rotor_wrench([hi2, lo2, hi2, lo2], p)[3])
        assert p.u_min[1:] == pytest.approx(-p.u_max[1:])


# --------------------------------------------------------------------------------------------
# disturbances (model.md §5 coupling, model.md §6 schedule)
# --------------------------------------------------------------------------------------------
def test_wind_coupling_hand_values():
    c = WindCoupling(force_gain=(0.1, 0.2, 0.3), torque_gain=(0.01, 0.02, 0.004))
    F, Tw = c.wrench([1.0, -2.0, 3.0, 0.5, -1.0, 2.0])
    assert F == pytest.approx((0.1, -0.4, 0.9)) and Tw == pytest.approx((0.005, -0.02, 0.008))
    F, Tw = WindCoupling().wrench([2.0, -3.0, 0.5, 4.0, -2.0, 3.0])
    assert F == pytest.approx((0.4, -0.6, 0.1)) and Tw == pytest.approx((0.08, -0.04, 0.006))
    assert WindCoupling(force_gain=(0, 0, 0), torque_gain=(0, 0, 0)).wrench([1.0] * 6) == ((0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match=r"'wind_coupling.force_gain' needs 3 finite non-negative values"):
        WindCoupling(force_gain=(-1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"'wind_coupling.torque_gain' needs 3"):
        WindCoupling(torque_gain=(-0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"'wind_coupling.torque_gain' needs 3"):
        WindCoupling(torque_gain=(0.1, 0.0))
    with pytest.raises(ValueError, match=r"'wind_coupling.force_gain' needs 3"):
        WindCoupling(force_gain=(0.1, float('nan'), 0.0))


def test_uncertainty_schedule_hand_values():
    u = UncertaintySchedule(mass_window=(10.0, 30.0), amplitude=0.4, frequency=0.5, gamma=0.1,
                            du_window=(40.0, 50.0), du=(2.0, 0.5, 0.5, 0.05))
    assert u.active
    assert u.at(9.99, 0.5, (1.0, 2.0, 3.0)) == {}
    t = 12.0
    fac = 1 + 0.4 * math.sin(0.5 * t)
    got = u.at(t, 0.5, (1.0, 2.0, 3.0))
    assert got['mass'] == pytest.approx(0.5 * (fac + 0.1))
    assert got['inertia'] == pytest.approx((fac, 2 * fac, 3 * fac))
    assert 'input_disturbance' not in got
    assert set(u.at(10.0, 0.5, (1, 1, 1))) == {'mass', 'inertia'}     # window start is inside
    assert u.at(30.0, 0.5, (1, 1, 1)) == {}                           # window end is outside
    got = u.at(40.0, 0.5, (1, 1, 1))
    assert got == {'input_disturbance': (2.0, 0.5, 0.5, 0.05), 'disturbance_after_mixer': False}
    assert u.at(50.0, 0.5, (1, 1, 1)) == {}
    assert not UncertaintySchedule().active
    assert UncertaintySchedule(du_window=(1.0, 2.0)).active and UncertaintySchedule(mass_window=(1.0, 2.0)).active
    # gamma ~ U(-0.125, 0.125), seeded
    gammas = [UncertaintySchedule(seed=s).gamma for s in range(200)]
    assert min(gammas) >= -0.125 and max(gammas) < 0.125
    assert min(gammas) < -0.1 and max(gammas) > 0.1                  # spans the interval
    assert UncertaintySchedule(seed=3).gamma == UncertaintySchedule(seed=3).gamma
    with pytest.raises(ValueError, match='amplitude'):
        UncertaintySchedule(amplitude=1.0)
    assert UncertaintySchedule(amplitude=0.0, mass_window=(0.0, 1.0), gamma=0.0).at(0.5, 2.0, (1, 1, 1))['mass'] == 2.0
    with pytest.raises(ValueError, match='mass_window'):
        UncertaintySchedule(mass_window=(2.0, 1.0))
    with pytest.raises(ValueError, match='du_window'):
        UncertaintySchedule(du_window=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"'uncertainty.du' needs 4 finite values"):
        UncertaintySchedule(du=(1.0, 2.0, 3.0))
    # du may be negative (it is a disturbance, not a gain)
    assert UncertaintySchedule(du=(-1.0, -0.1, 0.0, 0.0), du_window=(0, 1)).at(0.5, 1, (1, 1, 1))[
        'input_disturbance'] == (-1.0, -0.1, 0.0, 0.0)


# --------------------------------------------------------------------------------------------
# trajectories: derivatives by finite differences, shapes by hand
# --------------------------------------------------------------------------------------------
KINDS = {'hover': {}, 'line': {'direction': (1.0, 2.0, -0.5), 'speed': 0.7, 't_ramp': 1.5},
         'helix': {'radius': 1.3, 'period': 11.0, 'climb_rate': 0.1, 't_ramp': 2.0},
         'figure8': {'size_x': 2.0, 'size_y': 1.2, 'incline': 0.4, 'period': 17.0, 't_ramp': 2.5},
         'square': {'side': 1.5, 'altitude': 0.8, 'segment_time': 4.0}}


@pytest.mark.parametrize('kind', list(KINDS))
def test_trajectory_derivatives_are_consistent(kind):
    traj = make_trajectory(kind, origin=(0.5, -1.0, 0.2), yaw=0.3, **KINDS[kind])
    eps = 1e-5
    for t in (0.3, 1.0, 1.9, 2.6, 3.3, 5.0, 7.7, 13.1, 30.2):
        ref = traj.preview(t - eps, 3, eps)
        assert ref.vel[1] == pytest.approx((ref.pos[2] - ref.pos[0]) / (2 * eps), abs=1e-7)
        assert ref.acc[1] == pytest.approx((ref.vel[2] - ref.vel[0]) / (2 * eps), abs=1e-6)
        assert ref.yaw == pytest.approx([0.3] * 3) and ref.yaw_rate == pytest.approx([0.0] * 3)
    # every trajectory starts at rest at its origin
    p, v, a, yaw, rate = traj.sample(0.0)
    assert p == pytest.approx([0.5, -1.0, 0.2], abs=1e-15)
    assert v == pytest.approx([0, 0, 0], abs=1e-15) and yaw == 0.3 and rate == 0.0
    if kind != 'square':
        assert a == pytest.approx([0, 0, 0], abs=1e-15)
    # and a preview samples t0 + j h
    assert traj.preview(2.0, 4, 0.05).t == pytest.approx([2.0, 2.05, 2.1, 2.15])


def test_speed_ramp_hand_values():
    line = make_trajectory('line', direction=(3.0, 0.0, 4.0), speed=2.0, t_ramp=2.0)
    d = np.array([0.6, 0.0, 0.8])
    p, v, a, _, _ = line.sample(1.0)                  # x = 1/2: s = 2 (1/8 - 1/32), ds = 1/2, dds = 3/4
    assert p == pytest.approx(2.0 * 2 * (1 / 8 - 1 / 32) * d)
    assert v == pytest.approx(2.0 * 0.5 * d) and a == pytest.approx(2.0 * 0.75 * d)
    p, v, a, _, _ = line.sample(5.0)                  # cruising: s = t - t_ramp / 2
    assert p == pytest.approx(2.0 * 4.0 * d) and v == pytest.approx(2.0 * d) and a == pytest.approx([0, 0, 0])
    p, v, _, _, _ = line.sample(-1.0)                 # before t = 0: at rest at the origin
    assert p == pytest.approx([0, 0, 0]) and v == pytest.approx([0, 0, 0])
    p, v, a, _, _ = make_trajectory('line', speed=1.0, t_ramp=0.0).sample(3.0)
    assert np.linalg.norm(p) == pytest.approx(3.0) and np.linalg.norm(v) == pytest.approx(1.0)
    assert a == pytest.approx([0, 0, 0])
    with pytest.raises(ValueError, match='non-zero'):
        make_trajectory('line', direction=(0, 0, 0))


def test_helix_and_figure8_hand_values():
    R, T, vz = 1.3, 11.0, 0.1
    helix = make_trajectory('helix', radius=R, period=T, climb_rate=vz, t_ramp=2.0)
    t = 6.0
    th, w = 2 * math.pi / T * (t - 1.0), 2 * math.pi / T
    p, v, a, _, _ = helix.sample(t)
    assert p == pytest.approx([R * math.sin(th), R * (1 - math.cos(th)), vz * (t - 1.0)])
    assert v == pytest.approx([R * w * math.cos(th), R * w * math.sin(th), vz])
    assert a == pytest.approx([-R * w * w * math.sin(th), R * w * w * math.cos(th), 0.0], abs=1e-12)
    f8 = make_trajectory('figure8', size_x=2.0, size_y=1.2, incline=0.4, period=17.0, t_ramp=2.5)
    t = 9.0
    th = 2 * math.pi / 17.0 * (t - 1.25)
    p, _, _, _, _ = f8.sample(t)
    assert p == pytest.approx([2.0 * math.sin(th), 0.6 * math.sin(2 * th), 0.4 * math.sin(th)])


def test_default_shapes_are_the_documented_ones():
    """docs/model.md 6.1 / README: the defaults, checked against the shape formulas by hand."""
    t = 9.0
    p, _, _, _, _ = make_trajectory('helix').sample(t)          # r 1 m, 15 s per turn, +5 cm/s, 3 s ramp
    th = 2 * math.pi / 15.0 * (t - 1.5)
    assert p == pytest.approx([math.sin(th), 1 - math.cos(th), 0.05 * (t - 1.5)])
    p, _, _, _, _ = make_trajectory('figure8').sample(t)        # 2 m x 1 m, 0.5 m incline, 20 s, 3 s ramp
    th = 2 * math.pi / 20.0 * (t - 1.5)
    assert p == pytest.approx([2.0 * math.sin(th), 0.5 * math.sin(2 * th), 0.5 * math.sin(th)])
    p, v, _, _, _ = make_trajectory('line').sample(t)           # along (1, 1, 0.5), 0.5 m/s, 2 s ramp
    d = np.array([1.0, 1.0, 0.5]) / 1.5
    assert p == pytest.approx(0.5 * (t - 1.0) * d) and v == pytest.approx(0.5 * d)
    sq = make_trajectory('square')                               # 2 m side at 1 m, 5 s segments
    assert sq.sample(5.0)[0] == pytest.approx([0, 0, 1.0]) and sq.sample(10.0)[0] == pytest.approx([2.0, 0, 1.0])
    assert sq.sample(15.0)[0] == pytest.approx([2.0, 2.0, 1.0])


def test_trajectory_argument_checks_and_short_ramps():
    with pytest.raises(ValueError, match='origin'):
        make_trajectory('hover', origin=(0.0, 0.0))
    with pytest.raises(ValueError, match='origin'):
        make_trajectory('hover', origin=(0.0, float('nan'), 0.0))
    line = make_trajectory('line', direction=(0.3, 0.4, 0.0), speed=1.0, t_ramp=0.8)   # |d| = 0.5: normalised
    p, v, a, _, _ = line.sample(0.4)                            # half way up a 0.8 s ramp
    assert v == pytest.approx(0.5 * np.array([0.6, 0.8, 0.0])) and a == pytest.approx(1.5 / 0.8 * np.array(
        [0.6, 0.8, 0.0]))
    assert p == pytest.approx(0.8 * (1 / 8 - 1 / 32) * np.array([0.6, 0.8, 0.0]))
    ref = make_trajectory('line', speed=1.0, t_ramp=0.0).preview(1.0, 4, 0.5)   # no ramp: constant speed
    assert np.linalg.norm(ref.vel, axis=1) == pytest.approx(np.ones(4)) and ref.acc == pytest.approx(np.zeros((4, 3)))
    sq = make_trajectory('square', segment_time=0.5, side=1.0, altitude=2.0)
    assert sq.sample(1.0)[0] == pytest.approx([1.0, 0.0, 2.0])


def test_square_corners_and_laps():
    sq = make_trajectory('square', side=1.5, altitude=0.8, segment_time=4.0, origin=(1.0, 0.0, 0.0))
    corners = [(0, 0, 0.8), (1.5, 0, 0.8), (1.5, 1.5, 0.8), (0, 1.5, 0.8), (0, 0, 0.8)]
    for k, c in enumerate(corners):
        p, v, a, _, _ = sq.sample(4.0 * (k + 1))
        assert p == pytest.approx(np.array(c) + [1.0, 0, 0], abs=1e-12)
        assert v == pytest.approx([0, 0, 0], abs=1e-12) and a == pytest.approx([0, 0, 0], abs=1e-12)
    # mid-segment of the first side: minimum-jerk s(1/2) = 1/2, speed 30/16 L/T, no acceleration
    p, v, a, _, _ = sq.sample(4.0 + 2.0)
    assert p == pytest.approx([1.0 + 0.75, 0, 0.8]) and v == pytest.approx([1.5 * 30 / 16 / 4.0, 0, 0])
    assert a == pytest.approx([0, 0, 0], abs=1e-12)
    # the fourth side back to the first corner, half way: (0, L/2, z)
    assert sq.sample(4.0 * 4 + 2.0)[0] == pytest.approx([1.0, 0.75, 0.8])
    # later laps repeat the four sides, not the climb
    for lap in (1, 2, 3):
        for k in range(4):
            t = 4.0 * (1 + 4 * lap + k) + 1.3
            assert sq.sample(t)[0] == pytest.approx(sq.sample(4.0 * (1 + k) + 1.3)[0]), t
    with pytest.raises(ValueError, match='segment_time'):
        make_trajectory('square', segment_time=0.0)

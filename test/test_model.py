"""The truth model and the controllers' model against hand-derived cases."""
import math

import numpy as np
import pytest

from quad_psmc.io.config import config_dir, load_params_file, quad_params
from quad_psmc.core.model import (Plant, QuadParams, RotorMixer, body_to_euler_rates, controller_model,
                             euler_from_quaternion, euler_rates_to_body, plant_to_paper, paper_to_plant,
                             quaternion_from_euler, rotation_zyx)

P = QuadParams()


def test_table1_yaml_matches_the_paper():
    flat = load_params_file(config_dir() / 'quadrotor.yaml')
    assert quad_params(flat) == QuadParams()  # defaults of QuadParams are Table 1


def test_input_bounds_of_eq28():
    # eq. 28: T <= 9.3585, |tau_x|,|tau_y| <= 0.5849, |tau_z| <= 0.0507
    assert P.u_max == pytest.approx([9.3585, 0.5849, 0.5849, 0.0507], abs=1e-4)
    assert P.u_min == pytest.approx([0.0, -0.5849, -0.5849, -0.0507], abs=1e-4)


def test_hover_equilibrium_stays_put():
    plant = Plant(P, dt=0.01, substeps=5, state=np.zeros(12))
    for _ in range(500):
        applied = plant.step([P.m * P.g, 0, 0, 0])
    assert applied == pytest.approx([P.m * P.g, 0, 0, 0], abs=1e-12)
    assert np.max(np.abs(plant.s)) < 1e-10


def test_free_fall_with_drag_matches_closed_form():
    # zero thrust: m v' = -m g - kz v  =>  v(t) = -(m g / kz)(1 - exp(-kz t / m))
    plant = Plant(P, dt=0.01, substeps=5)
    for _ in range(100):
        plant.step([0, 0, 0, 0])
    t = 1.0
    tau = P.m / P.kz
    v = -P.g * tau * (1 - math.exp(-t / tau))
    z = -P.g * tau * (t - tau * (1 - math.exp(-t / tau)))
    assert plant.s[5] == pytest.approx(v, rel=1e-9)
    assert plant.s[2] == pytest.approx(z, rel=1e-9)
    assert abs(z + 0.5 * P.g * t**2) < 1e-2  # and it is almost 1/2 g t^2


def test_pure_roll_torque_spin_up():
    # hover thrust plus tau_x: p' = tau_x / Ix (no coupling with q = r = 0), phi = 1/2 p' t^2
    tau = 0.01
    plant = Plant(P, dt=0.01, substeps=5)
    for _ in range(10):
        plant.step([P.m * P.g, tau, 0, 0])
    t = 0.1
    assert plant.s[9] == pytest.approx(tau / P.Ix * t, rel=1e-9)
    assert plant.s[6] == pytest.approx(0.5 * tau / P.Ix * t**2, rel=1e-9)
    assert abs(plant.s[10]) < 1e-14 and abs(plant.s[11]) < 1e-14


def test_yaw_torque_spin_up_and_gyroscopic_coupling():
    # spinning in yaw then rolling: q' = (Iz - Ix) r p / Iy, the sign the Euler equations give
    plant = Plant(P, dt=0.001, substeps=1)
    plant.s = (0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5, 0.0, 2.0)  # p = 0.5, r = 2 rad/s
    d = plant.step([P.m * P.g, 0, 0, 0])
    assert d[0] == pytest.approx(P.m * P.g)
    q = plant.s[10]
    assert q == pytest.approx((P.Iz - P.Ix) * 2.0 * 0.5 / P.Iy * 0.001, rel=1e-3)


def test_mixer_inverse_and_rotor_clipping():
    mix = RotorMixer(P)
    u = np.array([5.0, 0.05, -0.03, 0.01])
    w = mix.rotor_speeds(u)
    assert np.all((w > 0) & (w < P.w_max))
    assert P.mixer @ w**2 == pytest.approx(u, rel=1e-12)
    assert mix.apply(u) == pytest.approx(u, rel=1e-12)  # inside the envelope: applied = commanded
    # far beyond the envelope every rotor clips to [0, w_max]
    big = mix.apply([100.0, 0, 0, 0])
    assert big == pytest.approx([4 * P.b * P.w_max**2, 0, 0, 0])
    # a yaw torque beyond +-2 d w_max^2 saturates and, as on a real vehicle, costs roll/pitch authority
    ap = mix.apply([P.m * P.g, 0.2, 0.0, 0.2])
    assert ap[3] <= P.u_max[3] + 1e-12
    w2 = np.linalg.solve(P.mixer, ap)
    assert np.all(w2 >= -1e-9) and np.all(w2 <= P.w_max**2 + 1e-6)
    with pytest.raises(ValueError, match='non-finite'):
        mix.apply([np.nan, 0, 0, 0])


def test_euler_kinematics_are_inverse_and_match_rotation():
    rng = np.random.default_rng(3)
    for _ in range(50):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        rates = rng.normal(size=3)
        om = euler_rates_to_body(phi, theta, rates)
        assert body_to_euler_rates(phi, theta, om) == pytest.approx(rates, abs=1e-12)
        q = quaternion_from_euler(phi, theta, psi)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert euler_from_quaternion(*q) == pytest.approx((phi, theta, psi), abs=1e-12)
    # R e_z of eq. 1 equals the thrust direction used in docs/model.md §3's translational equations
    phi, theta, psi = 0.3, -0.2, 1.1
    ez = rotation_zyx(phi, theta, psi)[:, 2]
    x = np.zeros(12)
    x[6], x[8], x[10] = phi, theta, psi
    acc = controller_model(x, [P.m, 0, 0, 0], P)
    assert [acc[1], acc[3], acc[5] + P.g] == pytest.approx(ez, abs=1e-12)


def test_state_layout_round_trip():
    x = np.arange(12) * 0.05
    assert plant_to_paper(paper_to_plant(x)) == pytest.approx(x, abs=1e-12)


def test_substeps_converge():
    # the default 5 substeps (2 ms) agree with 40 substeps to a micrometre after 3 s of
    # aggressive flight (27 m travelled): far below any tracking error this project reports
    def run(n):
        plant = Plant(P, dt=0.01, substeps=n, state=np.zeros(12))
        for k in range(300):
            plant.step([P.m * P.g * 1.05, 0.02 * math.sin(k / 10), 0.01, 0.001])
        return np.array(plant.s)
    assert np.max(np.abs(run(5) - run(40))) < 1e-6


def test_quad_params_validation_messages():
    with pytest.raises(ValueError, match="unknown quadrotor parameter"):
        QuadParams.from_dict({'mass': 1.0})
    with pytest.raises(ValueError, match="'m' must be > 0"):
        QuadParams.from_dict({'m': -1.0})
    with pytest.raises(ValueError, match="'Ix' must be finite"):
        QuadParams.from_dict({'Ix': float('nan')})


def test_the_compiled_rk4_is_the_python_rk4_bit_for_bit(monkeypatch):
    """The plant's RK4 in C (core/native_rk4.py) gives the same doubles as the Python code, on
    random states, inputs, disturbances, masses, inertias and substep counts, and so a whole
    plant run is the same either way."""
    import shutil

    from quad_psmc.core import native_rk4
    from quad_psmc.core.model import derivative, derivative_params, rk4
    native = native_rk4.load()
    if native is None:
        assert not (shutil.which('gcc') or shutil.which('cc')), 'a C compiler is here but the RK4 did not build'
        pytest.skip('no C compiler: the plant runs the Python RK4')
    p = quad_params()
    rng = np.random.default_rng(7)
    scale = np.array([5, 5, 5, 3, 3, 3, 1.5, 1.2, 3, 8, 8, 8])
    for _ in range(3000):
        s = tuple(float(v) for v in rng.normal(size=12) * scale)
        T, tau = float(rng.uniform(0, 15)), tuple(float(v) for v in rng.normal(size=3) * 0.1)
        force, torque = tuple(rng.normal(size=3).tolist()), tuple((rng.normal(size=3) * 0.01).tolist())
        mass, inertia = float(rng.uniform(0.3, 0.7)), tuple(rng.uniform(2e-3, 9e-3, 3).tolist())
        n = int(rng.integers(1, 11))
        args = (T, tau, p, force, torque, mass, inertia)
        assert native.rk4(derivative_params(*args), s, 0.01 / n, n) == rk4(derivative(*args), s, 0.01 / n, n)
    runs = []
    for use_native in (True, False):
        plant = Plant(p, dt=0.01, substeps=5, state=[0, 0, 1, 0, 0, 0, 0.7, -0.5, 0.2, 1, -2, 0.5])
        plant.native = use_native
        for k in range(300):
            plant.step([p.m * p.g * (1 + 0.1 * math.sin(k / 10)), 0.01, -0.02, 0.001], force=(0.3, -0.1, 0.0),
                       mass=0.5 + 0.001 * k)
        runs.append(plant.s)
    assert runs[0] == runs[1]
    assert runs[0] != Plant(p, dt=0.01, substeps=5).s    # it moved: the comparison is not vacuous


def test_the_python_rk4_is_used_where_the_compiled_one_is_switched_off():
    import os
    import subprocess
    import sys
    code = ('from quad_psmc.core import native_rk4; from quad_psmc.core.model import Plant, QuadParams; '
            'p = Plant(QuadParams(), state=[0, 0, 1, 0, 0, 0, 0.3, 0.2, 0.1, 1, 2, 3]); p.step([5, 0, 0, 0]); '
            'print(native_rk4.load() is None, repr(p.s))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True,
                         env={**os.environ, 'QUAD_PSMC_NATIVE_PLANT': '0'}).stdout.split(' ', 1)
    here = Plant(QuadParams(), state=[0, 0, 1, 0, 0, 0, 0.3, 0.2, 0.1, 1, 2, 3])
    here.step([5, 0, 0, 0])
    assert out[0] == 'True' and out[1].strip() == repr(here.s)   # switched off: Python, the same state


def test_both_rk4s_fail_alike_and_take_only_whole_inputs():
    """A state that leaves the doubles stops the plant the same way on both paths (Python's math
    raises where the C library returns NaN); short inputs are refused, not padded with zeros; a
    float32 state is integrated in doubles; a plant can be copied (for process pools)."""
    import copy
    import pickle

    from quad_psmc.core import native_rk4
    from quad_psmc.core.model import derivative_params, integrate
    p = quad_params()
    for native in (True, False):
        for state, inertia in (([0] * 6 + [math.inf, 0, 0, 0, 0, 0], None), ([0.0] * 12, (0.0, 1e-3, 1e-3))):
            plant = Plant(p, state=state)
            plant.native = native
            with pytest.raises(FloatingPointError, match='non-finite'):
                plant.step([p.m * p.g, 0.01, 0, 0], inertia=inertia)
    s32 = np.array([0, 0, 1, 0.1, 0, 0, 0.3, 0.2, 0.1, 1, 2, 3], dtype=np.float32)
    args = (p.m * p.g, (0.01, 0.0, 0.0), p)
    assert integrate(s32, 0.002, 5, *args) == integrate(s32.astype(float), 0.002, 5, *args)
    assert integrate(s32, 0.002, 5, *args, native=False) == integrate(s32.astype(float), 0.002, 5, *args)
    native = native_rk4.load()
    if native is not None:
        with pytest.raises(ValueError, match='12 states'):
            native.rk4(derivative_params(*args), [0.0] * 11, 0.002, 5)
    with pytest.raises(ValueError, match='3 values'):
        derivative_params(p.m * p.g, (0.01, 0.0), p)
    plant = Plant(p)
    plant.step([p.m * p.g, 0.01, 0, 0])
    again = pickle.loads(pickle.dumps(plant))
    twin = copy.deepcopy(plant)
    for other in (again, twin):
        other.step([p.m * p.g, 0.01, 0, 0])
    plant.step([p.m * p.g, 0.01, 0, 0])
    assert again.s == twin.s == plant.s


def test_the_compiled_rk4_gives_each_thread_its_own_answer():
    """The C call runs without the GIL: threads integrating different states at once each get
    the Python code's answer for their own state (no shared buffer between calls)."""
    import threading

    from quad_psmc.core import native_rk4
    from quad_psmc.core.model import derivative, derivative_params, rk4
    native = native_rk4.load()
    if native is None:
        pytest.skip('no C compiler: the plant runs the Python RK4')
    p = quad_params()
    states = [tuple(float(v) for v in np.random.default_rng(i).normal(size=12)) for i in range(4)]
    wrong = []

    def work(s):
        args = (p.m * p.g, (0.01, -0.02, 0.003), p)
        want = rk4(derivative(*args), s, 0.002, 5)
        for _ in range(2000):
            if native.rk4(derivative_params(*args), s, 0.002, 5) != want:
                wrong.append(s)
                return
    threads = [threading.Thread(target=work, args=(s,)) for s in states]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not wrong

"""Invariants, checked with Hypothesis: hover is an equilibrium at any yaw; a torque-free
rigid body keeps its world-frame angular momentum (and its rotational energy); mirrored references
give mirrored commands; the rotor mixer round-trips inside the rotor limits and only ever applies
an achievable wrench; a bag's metrics do not depend on the order its messages were written in.

Examples are few and derandomized (profile in conftest.py): the same cases on every run.
"""
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bagtools import write_bag
from conftest import whole
from quad_psmc.analysis.analyze import analyze_bag
from quad_psmc.analysis.metrics import flatten
from quad_psmc.core.reference import Preview
from quad_psmc.controllers.dsmc import DSMC
from quad_psmc.controllers.ibc import IBC
from quad_psmc.controllers.nmpc import NMPC
from quad_psmc.controllers.psmc import PSMC
from quad_psmc.controllers.smc import SMC
from quad_psmc.core.model import Plant, QuadParams, RotorMixer, plant_derivative
from test_equations_controllers import DSMC_G, IBC_G, MPC_BASE, NMPC_Q, PSMC_G, SMC_G, rot
from test_equations_metrics import faulty_messages

P = QuadParams()
J = np.diag([P.Ix, P.Iy, P.Iz])
MIXER = RotorMixer(P)
CASCADES = {'dsmc': (DSMC, DSMC_G), 'smc': (SMC, SMC_G), 'ibc': (IBC, IBC_G)}

yaws = st.floats(-math.pi, math.pi)


def hover_preview(yaw, n=2, h=0.01, pos=(0.0, 0.0, 1.0)):
    t = np.arange(n) * h
    return Preview(t, np.tile(pos, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, yaw), np.zeros(n))


# --------------------------------------------------------------------------------------------
# hover equilibrium
# --------------------------------------------------------------------------------------------
@given(yaw=yaws, x=st.floats(-5, 5), y=st.floats(-5, 5), z=st.floats(0, 5))
def test_hover_is_an_equilibrium_at_any_yaw(yaw, x, y, z):
    s = (x, y, z, 0, 0, 0, 0, 0, yaw, 0, 0, 0)
    d = plant_derivative(s, P.m * P.g, (0.0, 0.0, 0.0), P)
    assert np.abs(d).max() < 1e-12
    plant = Plant(P, dt=0.01, substeps=5, state=s)
    for _ in range(20):
        applied = plant.step([P.m * P.g, 0, 0, 0])
    assert applied == pytest.approx([P.m * P.g, 0, 0, 0], rel=1e-12, abs=1e-15)
    assert np.array(plant.s) == pytest.approx(s, abs=1e-10)
    for mode, (cls, gains) in CASCADES.items():
        x0 = np.zeros(12)
        x0[[0, 2, 4, 10]] = x, y, z, yaw
        out = cls(P, 0.01, gains).compute(x0, hover_preview(yaw, pos=(x, y, z)))
        assert out.u == pytest.approx([P.m * P.g, 0, 0, 0], abs=1e-9), mode
        assert out.attitude_ref == pytest.approx([0.0, 0.0, yaw], abs=1e-12), mode


# --------------------------------------------------------------------------------------------
# torque-free rigid body
# --------------------------------------------------------------------------------------------
@settings(max_examples=15)
@given(phi=st.floats(-math.pi, math.pi), theta=st.floats(-0.5, 0.5), psi=yaws,
       w=st.tuples(*[st.floats(-2.0, 2.0)] * 3), thrust=st.floats(0.0, 9.0))
def test_torque_free_body_keeps_world_angular_momentum(phi, theta, psi, w, thrust):
    plant = Plant(P, dt=0.01, substeps=10, state=(0, 0, 0, 0, 0, 0, phi, theta, psi, *w))

    def momentum_and_energy(s):
        om = np.array(s[9:12])
        return rot(*s[6:9]) @ (J @ om), 0.5 * om @ J @ om
    L0, E0 = momentum_and_energy(plant.s)
    for _ in range(20):        # 0.2 s; thrust through the centre of mass exerts no torque
        plant.step([thrust, 0.0, 0.0, 0.0])
    L1, E1 = momentum_and_energy(plant.s)
    scale = max(np.linalg.norm(L0), 1e-6)
    assert np.linalg.norm(L1 - L0) <= 1e-9 * scale
    assert abs(E1 - E0) <= 1e-9 * max(E0, 1e-9)


# --------------------------------------------------------------------------------------------
# mirror symmetry (reflection through the x-z plane)
# --------------------------------------------------------------------------------------------
MIRROR_X = np.array([1, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, -1], float)     # paper state
MIRROR_S = np.array([1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1], float)     # plant state
MIRROR_U = np.array([1, -1, 1, -1], float)                                  # [T, tau_x, tau_y, tau_z]
MIRROR_ATT = np.array([-1, 1, -1], float)


def mirrored(ref: Preview) -> Preview:
    flip = np.array([1.0, -1.0, 1.0])
    return Preview(ref.t, ref.pos * flip, ref.vel * flip, ref.acc * flip, -ref.yaw, -ref.yaw_rate)


small = st.floats(-0.3, 0.3)


@st.composite
def problems(draw, n=2, h=0.01):
    x = np.array([draw(small) for _ in range(12)])
    x[10] = draw(st.floats(-3.0, 3.0))
    yaw_ref = x[10] + draw(st.floats(-3.0, 3.0))          # never a yaw error of exactly pi
    p0 = np.array([draw(small) for _ in range(3)])
    v0 = np.array([draw(small) for _ in range(3)])
    a0 = np.array([draw(small) for _ in range(3)])
    t = np.arange(n) * h
    ref = Preview(t, p0 + np.outer(t, v0) + 0.5 * np.outer(t**2, a0), v0 + np.outer(t, a0), np.tile(a0, (n, 1)),
                  np.full(n, yaw_ref), np.zeros(n))
    return x, ref


@given(prob=problems(), mode=st.sampled_from(sorted(CASCADES)))
def test_mirrored_references_give_mirrored_commands(prob, mode):
    x, ref = prob
    cls, gains = CASCADES[mode]
    a, b = cls(P, 0.01, gains), cls(P, 0.01, gains)
    for _ in range(3):                                     # three steps: the rate filters are mirrored too
        out, out_m = a.compute(x, ref), b.compute(x * MIRROR_X, mirrored(ref))
        assert out_m.u == pytest.approx(out.u * MIRROR_U, rel=1e-9, abs=1e-12)
        assert out_m.attitude_ref == pytest.approx(out.attitude_ref * MIRROR_ATT, abs=1e-12)
        x = x + 0.01 * np.roll(x, 1)


@given(s=st.tuples(*[small] * 12), u=st.tuples(st.floats(0, 9), small, small, st.floats(-0.05, 0.05)),
       wind=st.tuples(*[small] * 6))
def test_the_plant_is_mirror_symmetric(s, u, wind):
    s, u, wind = np.array(s), np.array(u), np.array(wind)
    F, Tw = wind[:3], wind[3:]
    d = np.array(plant_derivative(tuple(s), u[0], tuple(u[1:]), P, tuple(F), tuple(Tw)))
    um, Fm, Twm = u * MIRROR_U, F * [1, -1, 1], Tw * [-1, 1, -1]
    dm = np.array(plant_derivative(tuple(s * MIRROR_S), um[0], tuple(um[1:]), P, tuple(Fm), tuple(Twm)))
    assert dm == pytest.approx(d * MIRROR_S, rel=1e-12, abs=1e-13)
    # (the rotor mixer is not mirror symmetric once rotors clip: a mirror image of the vehicle
    # has its rotors' spin directions reversed, so clipping makes yaw torque of the other sign)


@pytest.mark.parametrize('cls,extra', [(NMPC, {'Q': NMPC_Q}), (PSMC, PSMC_G)])
def test_mirrored_references_give_mirrored_mpc_commands(cls, extra):
    rng = np.random.default_rng(4)
    for _ in range(3):
        x = rng.normal(0, 0.1, 12)
        x[[0, 2, 4]] += [1.0, 0.2, 1.0]
        t = np.arange(16) * 0.05
        v = rng.normal(0, 0.2, 3)
        ref = Preview(t, np.array([1.0, 0.0, 1.0]) + np.outer(t, v), np.tile(v, (16, 1)), np.zeros((16, 3)),
                      np.full(16, 0.2), np.zeros(16))
        a = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra))).compute(x, ref)
        b = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra))).compute(x * MIRROR_X, mirrored(ref))
        assert a.info['fallback'] is None and b.info['fallback'] is None
        assert b.u == pytest.approx(a.u * MIRROR_U, rel=1e-5, abs=1e-6)


# --------------------------------------------------------------------------------------------
# the rotor mixer
# --------------------------------------------------------------------------------------------
speeds = st.floats(P.w_min, P.w_max)


@given(w=st.tuples(speeds, speeds, speeds, speeds))
def test_mixer_round_trips_within_the_rotor_limits(w):
    w = np.array(w)
    u = P.mixer @ w**2
    assert MIXER.apply(u) == pytest.approx(u, rel=1e-9, abs=1e-12)
    assert MIXER.rotor_speeds(u) == pytest.approx(w, rel=1e-6, abs=1e-3)
    assert np.all(u >= P.u_min - 1e-12) and np.all(u <= P.u_max + 1e-12)


@given(u=st.tuples(st.floats(-5, 20), st.floats(-2, 2), st.floats(-2, 2), st.floats(-0.2, 0.2)))
def test_the_mixer_only_applies_achievable_wrenches(u):
    applied = MIXER.apply(u)
    w2 = np.linalg.solve(P.mixer, applied)
    assert np.all(w2 >= P.w_min**2 - 1e-6) and np.all(w2 <= P.w_max**2 + 1e-6)
    assert MIXER.apply(applied) == pytest.approx(applied, rel=1e-9, abs=1e-12)      # idempotent
    assert MIXER.rotor_speeds(u) ** 2 == pytest.approx(w2, rel=1e-9, abs=1e-6)


# --------------------------------------------------------------------------------------------
# a metric does not depend on the write order of the messages
# --------------------------------------------------------------------------------------------
MESSAGES = faulty_messages()
KEYS = ('steps', 'prmse_cm', 'armse_deg', 'max_position_error_m', 'cse', 'cee', 'compute_time_ms', 'settle_time_s')
_REFERENCE = {}


def metrics_of(messages, storage='mcap'):
    with tempfile.TemporaryDirectory() as d:
        m = analyze_bag(write_bag(Path(d) / 'bag', messages, storage))
    return flatten({k: m.get(k) for k in KEYS})


@settings(max_examples=8)
@given(order=st.permutations(range(len(MESSAGES))), storage=st.sampled_from(['mcap', 'sqlite3']))
def test_metrics_do_not_depend_on_the_write_order(order, storage):
    if 'in order' not in _REFERENCE:
        _REFERENCE['in order'] = metrics_of(MESSAGES)
    # the bag time follows the write order (as a recorder stamps arrival), the header stamps stay
    shuffled = [(MESSAGES[i][0], j, MESSAGES[i][2]) for j, i in enumerate(order)]
    assert metrics_of(shuffled, storage) == pytest.approx(_REFERENCE['in order'])

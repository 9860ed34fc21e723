"""The control laws against hand computations: the pseudo-sign and the boundary-layer
saturation by hand values, DSMC/SMC/IBC commands from their closed forms (model.md §4) with thrust and
attitude checked through a rotation matrix built here, the rate filter by its recursion, and the
NMPC (eq. 22) and PSMC (eq. 26) costs recomputed in numpy from the returned plan, every term
included (terminal, slack). No expected value is computed with a helper of the code under test.

MPC problems here run uncompiled (``compile: false``, CasADi's virtual machine): same optimum,
no C compiler run, so a mutated cost never waits for a 10-15 s build.
"""
import math

import numpy as np
import pytest

from quad_psmc.controllers.base import ControlOutput, Controller, FilteredDifference, thrust_and_attitude
from quad_psmc.core.reference import Preview
from quad_psmc.controllers.dsmc import DSMC, psign
from quad_psmc.controllers.ibc import IBC
from quad_psmc.controllers.nmpc import NMPC
from quad_psmc.controllers.ocp import canonical_euler, horizon_reference_sx
from quad_psmc.controllers.ocp.flatness import PreviewSX
from quad_psmc.io.config import gain_set
from quad_psmc.controllers.psmc import PSMC
from quad_psmc.controllers.smc import SMC
from quad_psmc.core.model import QuadParams
from quad_psmc.core.step import LEVEL_WARN, LEVEL_ERROR, ControlStep
from conftest import whole

P = QuadParams()
H = 0.01
EZ = np.array([0.0, 0.0, 1.0])
INERTIA = np.array([P.Ix, P.Iy, P.Iz])
DRAG = np.array([P.kx, P.ky, P.kz])
POS, VEL = [0, 2, 4, 6, 8, 10], [1, 3, 5, 7, 9, 11]

# explicit gains, distinct per channel (not read from the shipped YAML)
DSMC_G = {'lambda': [2.0, 2.5, 3.0, 15.0, 14.0, 3.0], 'mu': [0.3, 0.4, 0.35, 0.5, 0.6, 0.1],
          'sigma': [1.0, 1.5, 6.0, 40.0, 35.0, 15.0], 'eta': 0.05, 'saturate': False,
          'rate_filter_tau': 0.02, 'max_tilt_deg': 60.0}
SMC_G = {'lambda': [2.0, 2.5, 3.0, 15.0, 14.0, 3.0], 'k': [0.5, 0.6, 1.0, 2.0, 2.5, 0.3],
         'phi': [0.05, 0.06, 0.07, 0.1, 0.12, 0.05], 'eta': [1.0, 1.2, 6.0, 40.0, 35.0, 15.0],
         'rate_filter_tau': 0.02, 'max_tilt_deg': 60.0}
IBC_G = {'c1': [2.0, 2.2, 3.0, 15.0, 14.0, 1.0], 'c2': [3.0, 3.3, 6.0, 40.0, 38.0, 3.0],
         'lambda': [2.0, 2.4, 4.0, 20.0, 18.0, 1.0], 'chi_max': [1.0, 0.9, 1.1, 0.5, 0.4, 10.0],
         'int_band': [0.2, 0.25, 0.3, 0.1, 0.12, 1.0], 'rate_filter_tau': 0.02, 'max_tilt_deg': 60.0}


def rot(phi, theta, psi):
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return rz(psi) @ ry(theta) @ rx(phi)


def attitude_for(V, psi):
    """(T/m, phi, theta) with R(phi, theta, psi) e_z = V/|V|: rotate V by -psi, read the angles."""
    n = rot(0, 0, -psi) @ (np.asarray(V, float) / np.linalg.norm(V))   # = (c_phi s_theta, -s_phi, c_phi c_theta)
    return np.linalg.norm(V), math.asin(-n[1]), math.atan2(n[0], n[2])


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def gyro(x):
    """The gyroscopic terms of model.md §3 (Euler-angle rates of the paper state)."""
    return np.array([(P.Iy - P.Iz) / P.Ix * x[9] * x[11], (P.Iz - P.Ix) / P.Iy * x[7] * x[11],
                     (P.Ix - P.Iy) / P.Iz * x[7] * x[9]])


def preview_row(pos, vel, acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0, n=2, h=H):
    """A reference with constant acceleration over n rows (exact samples)."""
    t = np.arange(n) * h
    pos, vel, acc = (np.asarray(a, float) for a in (pos, vel, acc))
    return Preview(t, pos + np.outer(t, vel) + 0.5 * np.outer(t**2, acc), vel + np.outer(t, acc),
                   np.tile(acc, (n, 1)), yaw + yaw_rate * t, np.full(n, float(yaw_rate)))


def cascade_reference(x, ref, accel, att_rate=(0.0, 0.0)):
    """The cascade of model.md §4 by hand: position accelerations -> V -> T, phi_d, theta_d (measured
    yaw) -> attitude accelerations -> torques J (a - f). ``accel(i, e, e_dot, r_dd)``."""
    a = np.array([accel(i, ref.pos[0, i] - x[POS[i]], ref.vel[0, i] - x[VEL[i]], ref.acc[0, i]) for i in range(3)])
    V = a + DRAG / P.m * x[[1, 3, 5]] + P.g * EZ
    nV, phi_d, theta_d = attitude_for(V, x[10])
    refs = [(phi_d, att_rate[0]), (theta_d, att_rate[1]), (ref.yaw[0], ref.yaw_rate[0])]
    att = []
    for j, (r, rd) in enumerate(refs):
        e = r - x[POS[3 + j]]
        att.append(accel(3 + j, wrap(e) if j == 2 else e, rd - x[VEL[3 + j]], 0.0))
    tau = INERTIA * (np.array(att) - gyro(x))
    return np.array([P.m * nV, *tau]), np.array([phi_d, theta_d, ref.yaw[0]])


def small_state(rng, scale=1.0):
    x = rng.normal(0, 0.05 * scale, 12)
    x[[6, 8]] = rng.normal(0, 0.1 * scale, 2)
    x[10] = rng.uniform(-3, 3)
    return x


# --------------------------------------------------------------------------------------------
# pseudo-sign, saturation, rate filter, thrust/attitude
# --------------------------------------------------------------------------------------------
def test_psign_hand_values():
    assert psign(0.05, 0.05) == pytest.approx(0.5)
    assert psign(-0.15, 0.05) == pytest.approx(-0.75)
    assert psign(0.0, 0.05) == 0.0
    assert psign(1.0, 0.1) == pytest.approx(1 / 1.1)
    assert psign(-2.0, 2.0) == pytest.approx(-0.5)
    assert psign(1e6, 0.05) == pytest.approx(1.0, abs=1e-7)


def test_smc_boundary_layer_saturation_hand_values():
    c = SMC(P, H, SMC_G)
    # channel 0: lambda 2, k 0.5, phi 0.05, eta 1: s = e_dot + 2 e
    for e, e_dot, sat in ((0.01, 0.0, 0.4), (0.1, 0.0, 1.0), (-0.1, 0.05, -1.0), (0.0, -0.01, -0.2)):
        s = e_dot + 2.0 * e
        assert c._accel(0, e, e_dot, 0.3) == pytest.approx(0.3 + 2.0 * e_dot + 0.5 * sat + 1.0 * s)


def test_filtered_difference_recursion():
    f = FilteredDifference(0.01, 0.03, 2)
    alpha = 0.01 / 0.04
    assert f.update([1.0, -2.0]) == pytest.approx([0.0, 0.0])       # first sample: no rate yet
    r = f.update([1.1, -2.0])
    assert r == pytest.approx([alpha * 10.0, 0.0])
    r2 = f.update([1.1, -1.9])
    assert r2 == pytest.approx([alpha * 10.0 * (1 - alpha), alpha * 10.0])
    f.reset()
    assert f.rate == pytest.approx([0.0, 0.0])
    assert f.update([5.0, 5.0]) == pytest.approx([0.0, 0.0])
    g = FilteredDifference(0.01, 0.0, 1)                                 # tau = 0: the plain difference
    g.update([0.0])
    assert g.update([0.02]) == pytest.approx([2.0])


def test_thrust_and_attitude_realise_V():
    rng = np.random.default_rng(1)
    for _ in range(50):
        V = np.array([*rng.normal(0, 2, 2), rng.uniform(5, 15)])
        psi = rng.uniform(-3, 3)
        T, phi, theta = thrust_and_attitude(V, psi, P.m, math.radians(80))
        assert T == pytest.approx(P.m * np.linalg.norm(V))
        assert rot(phi, theta, psi) @ EZ * T / P.m == pytest.approx(V, abs=1e-12)
    # tilt limit: the horizontal part is scaled to V3 tan(max_tilt), the vertical part kept
    T, phi, theta = thrust_and_attitude([10, 0, 1], 0.0, 1.0, math.radians(60))     # integers are fine too
    assert T == pytest.approx(math.hypot(math.tan(math.radians(60)), 1.0))
    assert theta == pytest.approx(math.radians(60)) and phi == pytest.approx(0.0)
    T, phi, theta = thrust_and_attitude([0.0, 3.0, 1.0], 0.0, 1.0, math.radians(45))
    assert phi == pytest.approx(-math.radians(45)) and T == pytest.approx(math.sqrt(2))
    # never a downward thrust: V3 floored at 1e-3
    T, phi, theta = thrust_and_attitude([0, 0, -5], 0.0, 2.0, math.radians(60))
    assert T == pytest.approx(2e-3) and phi == 0.0 and theta == 0.0


# --------------------------------------------------------------------------------------------
# DSMC (model.md §4): a = r_a (1 + h lambda / 2) + lambda e_v + sigma s + mu s / (|s| + eta)
# --------------------------------------------------------------------------------------------
def dsmc_accel(g, h=H):
    lam, mu, sig = (np.asarray(g[k], float) for k in ('lambda', 'mu', 'sigma'))
    eta = g['eta']

    def accel(i, e, e_dot, r_dd):
        s = e_dot + lam[i] * e
        # the one-step prediction of r[k+1] from the reference's acceleration leaves h lambda r_a / 2
        return r_dd * (1 + 0.5 * h * lam[i]) + lam[i] * e_dot + sig[i] * s + mu[i] * s / (abs(s) + eta)
    return accel


def test_dsmc_vertical_channel_by_hand():
    """Level hover with a height error: T = m (g + a_z + k_z/m zd), no torque, level references."""
    c = DSMC(P, H, DSMC_G)
    x = np.zeros(12)
    x[4], x[5] = -0.01, 0.02                       # e_p = 0.01, e_v = -0.02: s = 0.01, psign(s) = 1/6
    out = c.compute(x, preview_row([0, 0, 0], [0, 0, 0]))
    s = -0.02 + 3.0 * 0.01
    a = 3.0 * -0.02 + 6.0 * s + 0.35 * s / (abs(s) + 0.05)
    assert out.u == pytest.approx([P.m * (P.g + a + P.kz / P.m * 0.02), 0, 0, 0], abs=1e-12)
    assert out.attitude_ref == pytest.approx([0, 0, 0], abs=1e-15)
    assert out.info['surfaces'][2] == pytest.approx(s)


def test_dsmc_roll_and_yaw_channels_by_hand():
    c = DSMC(P, H, DSMC_G)
    x = np.zeros(12)
    x[6], x[7] = 0.02, -0.1                        # roll error -0.02, rate error 0.1
    x[10] = -3.0                                   # yaw error wraps: 3 - (-3) = 6 -> 6 - 2 pi
    out = c.compute(x, preview_row([0, 0, 0], [0, 0, 0], yaw=3.0))
    s = 0.1 + 15.0 * -0.02
    a_phi = 15.0 * 0.1 + 40.0 * s + 0.5 * s / (abs(s) + 0.05)
    e_psi = 6.0 - 2 * math.pi
    s_psi = 3.0 * e_psi
    a_psi = 15.0 * s_psi + 0.1 * s_psi / (abs(s_psi) + 0.05)
    assert out.u == pytest.approx([P.m * P.g, P.Ix * a_phi, 0.0, P.Iz * a_psi], abs=1e-12)


@pytest.mark.parametrize('acc', [(0, 0, 0), (0.4, -0.3, 0.2)])
def test_dsmc_command_is_the_closed_form_at_random_states(acc):
    rng = np.random.default_rng(2)
    for _ in range(30):
        x = small_state(rng)
        # yaw error within +-2.5 rad: the one-step prediction never wraps across +-pi
        ref = preview_row(rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), acc,
                          yaw=wrap(x[10] + rng.uniform(-2.5, 2.5)), yaw_rate=rng.normal(0, 0.1))
        c = DSMC(P, H, DSMC_G)
        out = c.compute(x, ref)
        u, att = cascade_reference(x, ref, dsmc_accel(DSMC_G))
        assert out.u == pytest.approx(u, rel=1e-9, abs=1e-12)
        assert out.attitude_ref == pytest.approx(att, abs=1e-12)


def garble_rows_after_the_first(ref):
    """Row-0 laws read nothing else: rows 1.. are set to nonsense."""
    for a in (ref.pos, ref.vel, ref.acc):
        a[1:] = 1e3
    ref.yaw[1:], ref.yaw_rate[1:] = 2.0, -7.0
    return ref


@pytest.mark.parametrize('dt', [0.01, 0.02])
def test_dsmc_reads_row_0_and_its_own_step(dt):
    rng = np.random.default_rng(12)
    for _ in range(10):
        x = small_state(rng)
        ref = preview_row(rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.3, 3), h=dt,
                          yaw=wrap(x[10] + rng.uniform(-2.5, 2.5)), yaw_rate=rng.normal(0, 0.1))
        out = DSMC(P, dt, DSMC_G).compute(x, garble_rows_after_the_first(ref))
        u, att = cascade_reference(x, ref, dsmc_accel(DSMC_G, h=dt))
        assert out.u == pytest.approx(u, rel=1e-9, abs=1e-12)
        assert len(out.info['surfaces']) == 6 and out.info['saturated'] is False


@pytest.mark.parametrize('mode', ['smc', 'ibc'])
def test_cascades_read_row_0_and_their_own_step(mode):
    cls, g, accel = (SMC, SMC_G, smc_accel(SMC_G)) if mode == 'smc' else (IBC, IBC_G, None)
    rng = np.random.default_rng(13)
    x0, x1 = small_state(rng, 0.2), small_state(rng, 0.2)
    x0[10] = x1[10] = 0.1
    ref = preview_row([0.02, -0.01, 0.03], [0.01, 0, 0], [0.1, 0, 0], yaw=0.2, h=0.02)
    c = cls(P, 0.02, g)
    assert c.dt == 0.02
    att0 = c.compute(x0, garble_rows_after_the_first(ref)).attitude_ref
    out = c.compute(x1, ref)
    if mode == 'smc':
        _, att1 = cascade_reference(x1, ref, accel)
        rate = (0.02 / (0.02 + 0.02)) * (att1[:2] - att0[:2]) / 0.02     # the filter runs at dt = 0.02
        u, _ = cascade_reference(x1, ref, accel, att_rate=rate)
        assert out.u == pytest.approx(u, rel=1e-9, abs=1e-12)
        assert len(out.info['surfaces']) == 6
    else:
        assert out.info['integral'][:3] == pytest.approx(0.02 * ((ref.pos[0] - x0[[0, 2, 4]])
                                                                  + (ref.pos[0] - x1[[0, 2, 4]])))


def test_control_period_and_whole_gain_sets():
    # a law takes its whole gain dict from the caller (io.config.gain_set reads the set): built
    # from the tuned set it has its gains and the 10 ms period; missing gains are refused by name
    assert Controller(P).dt == 0.01                  # the base class's default period
    for cls in (DSMC, SMC, IBC, NMPC, PSMC):
        assert cls(P, 0.01, gain_set('tuned', cls.name)).dt == 0.01      # docs/model.md §4: h = 10 ms
    assert DSMC(P, 0.01, gain_set('tuned', 'dsmc')).lam == pytest.approx(gain_set('tuned', 'dsmc')['lambda'])
    assert SMC(P, 0.01, gain_set('tuned', 'smc')).k == pytest.approx(gain_set('tuned', 'smc')['k'])
    for cls in (DSMC, SMC, IBC):
        with pytest.raises(ValueError, match=rf"missing {cls.name} gain\(s\) \["):
            cls(P, 0.01, whole(cls.name, {}))
    with pytest.raises(ValueError, match="gain 'fallback_dsmc' missing"):
        NMPC(P, 0.01, whole('nmpc', {}))


def test_gain_edges_are_accepted_or_refused():
    zero = [0.0] * 6
    DSMC(P, H, dict(DSMC_G, mu=zero, sigma=zero, rate_filter_tau=0.0, max_tilt_deg=90.0))
    SMC(P, H, dict(SMC_G, k=zero, eta=zero, max_tilt_deg=45.0))
    IBC(P, H, dict(IBC_G, **{'lambda': zero}, max_tilt_deg=75.0))
    for bad, msg in (({'rate_filter_tau': -0.01}, 'rate_filter_tau'), ({'max_tilt_deg': 0.0}, 'max_tilt_deg'),
                     ({'max_tilt_deg': 90.5}, 'max_tilt_deg'), ({'sigma': [100.0] + [1.0] * 5}, 'h sigma < 1'),
                     ({'mu': [-1e-9] + [0.0] * 5}, "'mu' must be >= 0"),
                     ({'lambda': [0.0] + [1.0] * 5}, "'lambda' must be > 0")):
        with pytest.raises(ValueError, match=msg):
            DSMC(P, H, dict(DSMC_G, **bad))
    DSMC(P, H, dict(DSMC_G, sigma=[99.0] + [1.0] * 5))   # h sigma = 0.99 < 1 is fine


def test_a_gain_set_missing_a_key_is_named(tmp_path, monkeypatch):
    from quad_psmc.io.config import config_dir
    src = config_dir()
    (tmp_path / 'controllers').mkdir()
    text = (src / 'controllers' / 'tuned.yaml').read_text()
    lines = [ln for ln in text.splitlines() if not ln.strip().startswith('k:')]   # smc.k only
    (tmp_path / 'controllers' / 'tuned.yaml').write_text('\n'.join(lines) + '\n')
    monkeypatch.setenv('QUAD_PSMC_CONFIG_DIR', str(tmp_path))
    g = dict(SMC_G)
    del g['k']
    with pytest.raises(ValueError, match=r"missing smc gain\(s\) \['k'\]"):
        SMC(P, H, g)


def test_dsmc_second_step_uses_the_filtered_angle_rates():
    rng = np.random.default_rng(3)
    c = DSMC(P, H, DSMC_G)
    x0, x1 = small_state(rng), small_state(rng)
    ref = preview_row([0.1, 0, 0], [0.05, 0, 0], yaw=0.2)
    att0 = c.compute(x0, ref).attitude_ref
    _, att1 = cascade_reference(x1, ref, dsmc_accel(DSMC_G))
    rate = (0.01 / (0.02 + 0.01)) * (att1[:2] - att0[:2]) / 0.01
    u, _ = cascade_reference(x1, ref, dsmc_accel(DSMC_G), att_rate=rate)
    assert c.compute(x1, ref).u == pytest.approx(u, rel=1e-9, abs=1e-12)
    c.reset()                                          # reset forgets the previous angles
    u, _ = cascade_reference(x1, ref, dsmc_accel(DSMC_G))
    assert c.compute(x1, ref).u == pytest.approx(u, rel=1e-9, abs=1e-12)


def test_dsmc_saturation_clips_to_eq28():
    x = np.zeros(12)
    x[4], x[6], x[10] = -2.0, 0.5, 1.0
    ref = preview_row([0, 0, 0], [0, 0, 0])
    free = DSMC(P, H, DSMC_G).compute(x, ref)
    u, _ = cascade_reference(x, ref, dsmc_accel(DSMC_G))
    assert free.u == pytest.approx(u, rel=1e-9) and not free.info['saturated']
    assert free.u[0] > P.u_max[0] and free.u[1] < P.u_min[1]          # the hand case is beyond the box
    sat = DSMC(P, H, dict(DSMC_G, saturate=True)).compute(x, ref)
    assert sat.u == pytest.approx(np.minimum(np.maximum(u, P.u_min), P.u_max), rel=1e-12)
    assert sat.info['saturated']
    inside = DSMC(P, H, dict(DSMC_G, saturate=True)).compute(np.zeros(12), ref)
    assert not inside.info['saturated'] and inside.u == pytest.approx([P.m * P.g, 0, 0, 0])


# --------------------------------------------------------------------------------------------
# SMC and IBC (Table 3)
# --------------------------------------------------------------------------------------------
def smc_accel(g):
    lam, k, phi, eta = (np.asarray(g[n], float) for n in ('lambda', 'k', 'phi', 'eta'))

    def accel(i, e, e_dot, r_dd):
        s = e_dot + lam[i] * e
        return r_dd + lam[i] * e_dot + k[i] * min(1.0, max(-1.0, s / phi[i])) + eta[i] * s
    return accel


def test_smc_command_is_the_closed_form():
    rng = np.random.default_rng(4)
    for _ in range(30):
        x = small_state(rng)
        ref = preview_row(rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.3, 3),
                          yaw=rng.uniform(-3, 3), yaw_rate=rng.normal(0, 0.1))
        out = SMC(P, H, SMC_G).compute(x, ref)
        u, att = cascade_reference(x, ref, smc_accel(SMC_G))
        assert out.u == pytest.approx(u, rel=1e-9, abs=1e-12)
        assert out.attitude_ref == pytest.approx(att, abs=1e-12)
        lam = np.asarray(SMC_G['lambda'])
        s_pos = (ref.vel[0] - x[[1, 3, 5]]) + lam[:3] * (ref.pos[0] - x[[0, 2, 4]])
        assert out.info['surfaces'][:3] == pytest.approx(s_pos)


def test_ibc_integral_by_hand():
    c = IBC(P, H, IBC_G)
    # channel 1 (y): c1 2.2, c2 3.3, lambda 2.4, chi_max 0.9, band 0.25
    a = c._accel(1, 0.1, -0.05, 0.2)                       # inside the band: chi = h e1 = 0.001
    chi = 0.01 * 0.1
    assert c.chi[1] == pytest.approx(chi)
    e2 = -0.05 + 2.2 * 0.1 + 2.4 * chi
    assert a == pytest.approx(0.2 + 2.2 * -0.05 + 3.4 * 0.1 + 3.3 * e2)
    c._accel(1, 0.3, 0.0, 0.0)                             # outside the band: chi held
    assert c.chi[1] == pytest.approx(chi)
    c._accel(1, 0.25, 0.0, 0.0)                            # on its edge: integrated
    assert c.chi[1] == pytest.approx(chi + 0.0025)
    chi += 0.0025
    c.chi[1] = 0.8999
    c._accel(1, 0.2, 0.0, 0.0)                             # clamp at chi_max
    assert c.chi[1] == pytest.approx(0.9)
    c.chi[1] = -0.8999
    c._accel(1, -0.2, 0.0, 0.0)
    assert c.chi[1] == pytest.approx(-0.9)
    c.reset()
    assert c.chi == pytest.approx(np.zeros(6))
    assert c._info()['integral'] == pytest.approx(np.zeros(6))


def test_ibc_command_is_the_closed_form_over_steps():
    c1, c2, lam, band, cmax = (np.asarray(IBC_G[k], float) for k in ('c1', 'c2', 'lambda', 'int_band', 'chi_max'))
    rng = np.random.default_rng(5)
    ctrl = IBC(P, H, IBC_G)
    chi = np.zeros(6)

    def accel(i, e, e_dot, r_dd):
        if abs(e) <= band[i]:
            chi[i] = min(cmax[i], max(-cmax[i], chi[i] + H * e))
        return r_dd + c1[i] * e_dot + (1 + lam[i]) * e + c2[i] * (e_dot + c1[i] * e + lam[i] * chi[i])
    ref = preview_row([0.05, -0.04, 0.05], [0.02, 0, 0], [0.1, 0, 0], yaw=0.4)
    x = small_state(rng, scale=0.2)
    x[10] = 0.1                                            # every error inside its integration band
    out = ctrl.compute(x, ref)
    u, _ = cascade_reference(x, ref, accel)
    assert out.u == pytest.approx(u, rel=1e-9, abs=1e-12)
    assert out.info['integral'] == pytest.approx(chi)
    assert np.count_nonzero(chi) == 6


# --------------------------------------------------------------------------------------------
# NMPC and PSMC: the cost of the returned plan, recomputed term by term
# --------------------------------------------------------------------------------------------
def line_preview(N, h, v=(0.4, -0.2, 0.1), p0=(1.0, 0.0, 1.0), yaw=0.3):
    """Constant velocity: zero acceleration, so the flatness attitude references are level."""
    t = np.arange(N + 1) * h
    v = np.asarray(v, float)
    return Preview(t, np.asarray(p0) + np.outer(t, v), np.tile(v, (N + 1, 1)), np.zeros((N + 1, 3)),
                   np.full(N + 1, yaw), np.zeros(N + 1))


def horizon_state_reference(ref, N):
    """Paper-state reference rows: position/velocity, level attitude, constant yaw, no rates."""
    r = np.zeros((N + 1, 12))
    r[:, [0, 2, 4]], r[:, [1, 3, 5]] = ref.pos, ref.vel
    r[:, 10], r[:, 11] = ref.yaw, ref.yaw_rate
    return r


MPC_BASE = {'solver': 'fatrop', 'horizon': 15, 'prediction_step': 0.05, 'integrator': 'rk4',
            'R': [1.0, 0.02, 0.03, 0.004], 'tol': 1e-9, 'max_iter': 200, 'mu_init': 1e-3, 'compile': False,
            'attitude_ref': 'flatness', 'attitude_rate_ref': 'diff', 'fallback_dsmc': gain_set('tuned', 'dsmc')}
NMPC_Q = [10.0, 1.0, 12.0, 1.5, 60.0, 10.0, 1.0, 0.1, 1.2, 0.2, 20.0, 2.0]
PSMC_G = {'lambda': [3.0, 3.5, 4.0, 10.0, 11.0, 3.0], 'mu': [0.5, 0.6, 0.5, 0.5, 0.4, 0.2],
          'sigma': [3.0, 3.2, 3.0, 4.0, 4.5, 2.0], 'eta': 0.05, 'reaching_law': 'linear',
          'Ws': [10.0, 11.0, 12.0, 0.1, 0.2, 1.0], 'Wt': [100.0, 90.0, 110.0, 1.0, 2.0, 10.0],
          'terminal_band': True, 'band_penalty': 1000.0}
X0_SMALL = np.array([1.05, 0.4, -0.03, -0.2, 0.98, 0.1, 0.02, 0.0, -0.01, 0.0, 0.35, 0.0])
X0_LARGE = np.array([0.0, 0.0, 0.8, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0])


def nmpc_cost(X, U, r, Q, Hw, R, u_ref):
    stage = sum(np.sum(Q * (r[k] - X[k])**2) + np.sum(R * (u_ref - U[k])**2) for k in range(len(U)))
    return stage, np.sum(Hw * (r[-1] - X[-1])**2)


@pytest.mark.parametrize('x0', [X0_SMALL, X0_LARGE])
def test_nmpc_cost_of_the_plan(x0):
    c = NMPC(P, 0.01, whole('nmpc', dict(MPC_BASE, Q=NMPC_Q, H_scale=7.0)))
    N, h = 15, 0.05
    ref = line_preview(N, h)
    out = c.compute(x0, ref)
    assert out.info['fallback'] is None, out.info['solver_status']
    X, U = c.last_plan
    assert X[0] == pytest.approx(x0)
    r = horizon_state_reference(ref, N)
    stage, terminal = nmpc_cost(X, U, r, np.array(NMPC_Q), 7.0 * np.array(NMPC_Q), np.array(MPC_BASE['R']),
                                np.array([P.m * P.g, 0, 0, 0]))
    assert terminal > 1e-4 * stage                     # the terminal term matters here
    assert out.info['cost'] == pytest.approx(stage + terminal, rel=1e-9)
    assert out.u == pytest.approx(np.clip(U[0], P.u_min, P.u_max))
    assert out.attitude_ref == pytest.approx([0.0, 0.0, 0.3], abs=1e-12)


def test_nmpc_explicit_terminal_weight():
    Hw = np.linspace(1.0, 12.0, 12)
    c = NMPC(P, 0.01, whole('nmpc', dict(MPC_BASE, Q=NMPC_Q, H=Hw.tolist())))
    ref = line_preview(15, 0.05)
    out = c.compute(X0_SMALL, ref)
    X, U = c.last_plan
    stage, terminal = nmpc_cost(X, U, horizon_state_reference(ref, 15), np.array(NMPC_Q), Hw,
                                np.array(MPC_BASE['R']), np.array([P.m * P.g, 0, 0, 0]))
    assert out.info['cost'] == pytest.approx(stage + terminal, rel=1e-9)
    assert NMPC(P, 0.01, whole('nmpc', dict(MPC_BASE, Q=NMPC_Q))).H == \
        pytest.approx(10 * np.array(NMPC_Q))   # model.md §4.2: H = 10 Q


def psmc_surfaces(X, r, lam):
    return (r[:, VEL] - X[:, VEL]) + lam * (r[:, POS] - X[:, POS])


@pytest.mark.parametrize('x0,penalty,band_active', [(X0_SMALL, 1000.0, False), (X0_LARGE, 1.0, True)])
def test_psmc_cost_of_the_plan(x0, penalty, band_active):
    """A cheap band penalty lets the large offset leave the terminal band: the slack term counts."""
    g = dict(MPC_BASE, **PSMC_G)
    g['band_penalty'] = penalty
    c = PSMC(P, 0.01, whole('psmc', g))
    N, h = 15, 0.05
    ref = line_preview(N, h)
    out = c.compute(x0, ref)
    assert out.info['fallback'] is None, out.info['solver_status']
    X, U = c.last_plan
    E = c.ocp.unpack(c._warm[0])[2]                    # the terminal slacks of the same solution
    lam, mu, sig = (np.array(PSMC_G[k]) for k in ('lambda', 'mu', 'sigma'))
    r = horizon_state_reference(ref, N)
    s = psmc_surfaces(X, r, lam)
    s0 = (r[0, VEL] - x0[VEL]) + lam * (r[0, POS] - x0[POS])
    s_ref = np.array([(1 - h * (sig + mu))**j * s0 for j in range(N + 1)])   # eq. 24, linear, closed form
    assert out.info['surfaces'] == pytest.approx(s0)
    R, Ws, Wt, rho = np.array(MPC_BASE['R']), np.array(PSMC_G['Ws']), np.array(PSMC_G['Wt']), penalty
    u_ref = np.array([P.m * P.g, 0, 0, 0])
    stage = sum(np.sum(R * (u_ref - U[j])**2) + np.sum(Ws * (s[j] - s_ref[j])**2) for j in range(N))
    terminal = np.sum(Wt * (s[N] - s_ref[N])**2)
    slack = rho * (np.sum(E) + np.sum(E**2))
    assert terminal > 1e-3 * stage                     # the terminal term matters here
    assert out.info['cost'] == pytest.approx(stage + terminal + slack, rel=1e-8, abs=1e-9)
    # the soft terminal band of eq. 27: |s_N| <= h mu / (1 - h sigma) + e, e >= 0
    band = h * mu / (1 - h * sig)
    assert np.all(np.abs(s[N]) <= band + E + 1e-7) and np.all(E >= -1e-7)
    assert out.info['terminal_band_active'] is band_active
    if band_active:
        assert slack > 1e-2 * terminal                 # the slack term matters here
        assert out.info['slack_max'] == pytest.approx(E.max(), abs=1e-12)
        assert out.info['band_active_total'] == 1
        # x, z leave the band upwards, y downwards: each needs its slack, and the band is tight there
        assert np.all(E[:3] > 1e-3) and np.sign(s[N, :3]) == pytest.approx([1, -1, 1])
        assert np.abs(s[N, :3]) == pytest.approx(band[:3] + E[:3], abs=1e-6)
        assert c.compute(x0, ref).info['band_active_total'] == 2      # counted per step
    else:
        assert out.info['slack_max'] < 1e-6


def test_psmc_without_band_and_with_the_psign_law():
    g = dict(MPC_BASE, **PSMC_G)
    g['reaching_law'], g['terminal_band'] = 'psign', False
    c = PSMC(P, 0.01, whole('psmc', g))
    N, h = 15, 0.05
    ref = line_preview(N, h)
    out = c.compute(X0_LARGE, ref)
    X, U = c.last_plan
    E = c.ocp.unpack(c._warm[0])[2]
    lam, mu, sig = (np.array(PSMC_G[k]) for k in ('lambda', 'mu', 'sigma'))
    r = horizon_state_reference(ref, N)
    s = psmc_surfaces(X, r, lam)
    s_ref = [(r[0, VEL] - X0_LARGE[VEL]) + lam * (r[0, POS] - X0_LARGE[POS])]
    for _ in range(N):                                 # eq. 15 with the pseudo-sign of eq. 20
        sj = s_ref[-1]
        s_ref.append((1 - h * sig) * sj - h * mu * sj / (np.abs(sj) + 0.05))
    s_ref = np.array(s_ref)
    u_ref = np.array([P.m * P.g, 0, 0, 0])
    R, Ws, Wt = np.array(MPC_BASE['R']), np.array(PSMC_G['Ws']), np.array(PSMC_G['Wt'])
    cost = (sum(np.sum(R * (u_ref - U[j])**2) + np.sum(Ws * (s[j] - s_ref[j])**2) for j in range(N))
            + np.sum(Wt * (s[N] - s_ref[N])**2) + 1000.0 * (np.sum(E) + np.sum(E**2)))
    assert out.info['cost'] == pytest.approx(cost, rel=1e-8, abs=1e-9)
    assert np.abs(E).max() < 1e-6                      # no band: no slack needed
    assert out.info['terminal_band_active'] is False
    band = h * mu / (1 - h * sig)
    assert np.any(np.abs(s[N, :3]) > band[:3] + 1e-3)   # and the terminal surfaces do leave the band


def test_psmc_info_without_a_solve():
    c = PSMC(P, 0.01, whole('psmc', dict(MPC_BASE, **PSMC_G)))
    c.force_failure(1)
    out = c.compute(X0_SMALL, line_preview(15, 0.05))
    assert out.info['fallback'] == 'dsmc'
    assert out.info['terminal_band_active'] is False and math.isnan(out.info['slack_max'])
    assert out.info['band_active_total'] == 0


@pytest.mark.parametrize('cls,extra', [(NMPC, {'Q': NMPC_Q}), (PSMC, PSMC_G)])
def test_solver_options_reach_the_ocp(cls, extra):
    c = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra, solver='ipopt', tol=3e-8, max_iter=77, mu_init=0.02)))
    out = c.compute(X0_SMALL, line_preview(15, 0.05))
    assert out.info['solver'] == 'ipopt' and out.info['fallback'] is None
    ocp = c.ocp
    assert (ocp.solver_name, ocp.tol, ocp.max_iter, ocp.mu_init) == ('ipopt', 3e-8, 77, 0.02)
    assert not ocp.compiled and ocp.N == 15 and ocp.h == 0.05 and ocp.integrator == MPC_BASE['integrator']
    assert ocp.name == f'{cls.name}_N15_h50ms_{MPC_BASE["integrator"]}'


@pytest.mark.parametrize('cls,extra', [(NMPC, {'Q': NMPC_Q}), (PSMC, PSMC_G)])
def test_compiled_solver_gives_the_same_plan(cls, extra):
    """compile: true builds (or loads from $QUAD_PSMC_CACHE_DIR) the C code of the same NLP."""
    ref = line_preview(15, 0.05)
    fast = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra, compile=True)))
    a = fast.compute(X0_SMALL, ref)
    assert fast.ocp.compiled
    b = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra))).compute(X0_SMALL, ref)
    assert a.u == pytest.approx(b.u, abs=1e-6) and a.info['cost'] == pytest.approx(b.info['cost'], rel=1e-6)


def test_predicted_plans_follow_the_spec3_model():
    """The plan's gaps against an RK4 / Euler step of model.md §3 written here (not ocp.numpy_step)."""
    def f(x, u):
        d = np.zeros(12)
        d[POS] = x[VEL]
        d[[1, 3, 5]] = rot(x[6], x[8], x[10]) @ EZ * u[0] / P.m - P.g * EZ - DRAG / P.m * x[[1, 3, 5]]
        d[[7, 9, 11]] = gyro(x) + np.asarray(u[1:]) / INERTIA
        return d

    def rk4(x, u, h):
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    for cls, extra, step in ((NMPC, {'Q': NMPC_Q}, rk4), (PSMC, dict(PSMC_G, integrator='euler'),
                                                         lambda x, u, h: x + h * f(x, u))):
        c = cls(P, 0.01, whole(cls.name, dict(MPC_BASE, **extra)))
        c.compute(X0_LARGE, line_preview(15, 0.05))
        X, U = c.last_plan
        gaps = [X[k + 1] - step(X[k], U[k], 0.05) for k in range(15)]
        assert np.abs(gaps).max() < 1e-7


# --------------------------------------------------------------------------------------------
# the MPC's measured-state branch, horizon reference and fallback (docs/model.md 4.2.2-4.2.5)
# --------------------------------------------------------------------------------------------
def test_canonical_euler_is_the_same_rotation_in_the_box():
    rng = np.random.default_rng(6)
    for _ in range(200):
        x = rng.normal(0, 1, 12)
        x[[6, 8, 10]] = rng.uniform(-9, 9, 3)
        c = canonical_euler(x)
        assert rot(*c[[6, 8, 10]]) == pytest.approx(rot(*x[[6, 8, 10]]), abs=1e-12)
        assert -math.pi <= c[6] < math.pi and -math.pi <= c[10] < math.pi and abs(c[8]) <= math.pi / 2
        flipped = abs(wrap(x[8])) > math.pi / 2
        assert c[9] == pytest.approx(-x[9] if flipped else x[9])
        assert c[[0, 1, 2, 3, 4, 5, 7, 11]] == pytest.approx(x[[0, 1, 2, 3, 4, 5, 7, 11]])
    # hand case: pitch 100 deg is roll 180, pitch 80, yaw 180
    x = np.zeros(12)
    x[8], x[9] = math.radians(100), 0.3
    c = canonical_euler(x)
    assert c[[6, 8, 10]] == pytest.approx([-math.pi, math.radians(80), -math.pi]) and c[9] == -0.3
    x[8], x[6] = 0.2, 2 * math.pi + 0.1                  # after a full roll: level again, in the box
    assert canonical_euler(x)[[6, 8]] == pytest.approx([0.1, 0.2])
    # theta = pi/2 exactly is inside |theta| <= pi/2: no branch change (the same attitude either
    # way, but the OCP's yaw error would jump by pi)
    x = np.zeros(12)
    x[6], x[8], x[9], x[10] = 0.3, math.pi / 2, 0.5, 0.2
    assert canonical_euler(x)[[6, 8, 9, 10]] == pytest.approx([0.3, math.pi / 2, 0.5, 0.2], abs=1e-12)
    # a state of ints (a hand-written initial state) is converted, not truncated
    xi = np.zeros(12, dtype=int)
    xi[6], xi[8] = 4, 2
    assert canonical_euler(xi)[[6, 8, 10]] == pytest.approx([4 + math.pi - 2 * math.pi, math.pi - 2, -math.pi])


def test_psmc_band_is_active_only_above_its_tolerance():
    """terminal_band_active: the largest terminal slack strictly above band_tol (eq. 27's soft band)."""
    c = PSMC(P, 0.01, whole('psmc', dict(MPC_BASE, **PSMC_G)))
    out = c.compute(X0_SMALL, line_preview(c.N, c.h))         # builds the OCP
    assert set(out.info) == {'band_active_total', 'cost', 'fallback', 'fallbacks_total', 'iterations', 'slack_max',
                             'solve_time_s', 'solver', 'solver_status', 'surfaces', 'terminal_band_active', 'u_raw'}
    total = c.band_active_total
    X, U = np.zeros((c.N + 1, 12)), np.zeros((c.N, 4))
    for e_max, active in ((c.band_tol, False), (2 * c.band_tol, True), (0.0, False)):
        E = np.full(6, e_max / 4)
        E[3] = e_max
        info = {}
        c._post(info, {'x': c.ocp.ocp.pack(X, U, E)})
        assert info['slack_max'] == e_max and info['terminal_band_active'] is active, e_max
    assert c.band_active_total == total + 1 and info['band_active_total'] == total + 1



def horizon_reference(ref, N, h, psi0, p, rate_mode, attitude_mode):
    """The code's horizon reference (a CasADi expression) evaluated numerically for ``ref``."""
    import casadi as ca
    n = N + 1
    v, psi = ca.SX.sym('v', PreviewSX.size(n)), ca.SX.sym('psi')
    feedforward, rates = float(attitude_mode == 'flatness'), float(rate_mode == 'diff')
    r, u_ref, att0 = horizon_reference_sx(PreviewSX.from_vector(v, n), psi, h, p, feedforward, rates)
    buf = np.zeros(PreviewSX.size(n))
    for view, arr in zip(PreviewSX.views(buf, n), (ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate)):
        view[:] = np.asarray(arr)[:n]
    out = ca.Function('horizon_reference', [v, psi], [r, u_ref, att0])(buf, psi0)
    return np.array(out[0]), np.array(out[1]), np.array(out[2]).ravel()

def test_horizon_reference_by_flatness():
    N, h = 6, 0.05
    t = np.arange(N + 1) * h
    acc = np.column_stack([0.8 * np.sin(3 * t), -0.5 + 0.2 * t, 0.3 * np.cos(2 * t)])
    yaw = 0.4 + 0.5 * t
    ref = Preview(t, np.outer(1 + t, [1.0, 2.0, 3.0]), np.tile([0.1, 0.2, 0.3], (N + 1, 1)), acc,
                  yaw - 2 * math.pi, np.full(N + 1, 0.5))        # the yaw of the preview on another branch
    r, u_ref, att0 = horizon_reference(ref, N, h, 0.3, P, 'diff', 'flatness')
    phi, theta = np.zeros(N + 1), np.zeros(N + 1)
    for j in range(N + 1):
        nV, phi[j], theta[j] = attitude_for(acc[j] + P.g * EZ, yaw[j])
        assert u_ref[j] == pytest.approx([P.m * nV, 0, 0, 0])
    assert r[:, [0, 2, 4]] == pytest.approx(ref.pos) and r[:, [1, 3, 5]] == pytest.approx(ref.vel)
    assert r[:, 6] == pytest.approx(phi) and r[:, 8] == pytest.approx(theta)
    # rates: central differences inside, one-sided at the ends
    for col, ang in ((7, phi), (9, theta)):
        rate = [(ang[1] - ang[0]) / h] + [(ang[j + 1] - ang[j - 1]) / (2 * h) for j in range(1, N)] + [
            (ang[N] - ang[N - 1]) / h]
        assert r[:, col] == pytest.approx(rate)
    assert r[:, 10] == pytest.approx(yaw)                # moved to the branch of the measured yaw
    assert r[:, 11] == pytest.approx(np.full(N + 1, 0.5))
    assert att0 == pytest.approx([phi[0], theta[0], yaw[0] - 2 * math.pi])
    r0, _, _ = horizon_reference(ref, N, h, 0.3, P, 'zero', 'level')
    assert r0[:, [6, 7, 8, 9]] == pytest.approx(np.zeros((N + 1, 4)))
    # a falling reference (a_z < -g) never asks for a downward thrust: V_z floored at 1e-3
    ref.acc[:] = [0.0, 0.0, -2 * P.g]
    _, u_ref, _ = horizon_reference(ref, N, h, 0.3, P, 'diff', 'flatness')
    assert u_ref[:, 0] == pytest.approx(np.full(N + 1, P.m * 1e-3))


def test_fallback_flies_the_last_plan_then_dsmc():
    c = NMPC(P, 0.01, whole('nmpc', dict(MPC_BASE, Q=NMPC_Q)))      # h = 0.05: one stage lasts five control steps
    ref = line_preview(15, 0.05)
    out = c.compute(X0_SMALL, ref)
    _, U = c.last_plan
    c.force_failure(80)
    for k in range(1, 80):
        out = c.compute(X0_SMALL, ref)
        j = k * 0.01 / 0.05
        if int(math.floor(j + 1e-9)) < 15:
            assert out.info['fallback'] == 'shifted'
            assert out.u == pytest.approx(np.clip(U[int(math.floor(j + 1e-9))], P.u_min, P.u_max))
        else:
            assert out.info['fallback'] == 'dsmc'         # the plan ran out after 15 stages = 75 steps
            assert np.all(out.u >= P.u_min) and np.all(out.u <= P.u_max)
    assert out.info['fallbacks_total'] == 79


def test_domain_guard_hands_a_tumbling_vehicle_to_the_rescue():
    class Law:
        horizon, needs_domain, preview_step = 0, True, None

        def compute(self, x, ref):
            return ControlOutput(u=np.array([1.0, 0, 0, 0]), attitude_ref=np.zeros(3))

    class Rescue(Law):
        def compute(self, x, ref):
            return ControlOutput(u=np.array([2.0, 0, 0, 0]), attitude_ref=np.zeros(3))
    step = ControlStep(Law(), P.m * P.g, 0.01, rescue=Rescue())
    ref = preview_row([0, 0, 0], [0, 0, 0])
    for i, lim in ((6, 1.5), (8, 1.5), (7, 30.0), (9, 30.0), (11, 30.0)):
        x = np.zeros(12)
        x[i] = lim * 0.999
        assert step(x, ref).u[0] == 1.0 and not step(x, ref).rescued
        x[i] = -lim
        out = step(x, ref)
        assert out.u[0] == 2.0 and out.rescued and out.level == LEVEL_WARN
    x = np.zeros(12)
    x[10], x[1] = 3.0, 50.0                               # yaw and velocities are not limited
    assert step(x, ref).u[0] == 1.0
    x[0] = math.nan
    out = step(x, ref)
    assert out.safe_hold and out.u == pytest.approx([P.m * P.g, 0, 0, 0]) and out.level == LEVEL_ERROR
    assert step.rescues == 5 and step.safe_holds == 1


def test_psmc_gain_defaults_and_checks():
    # every gain but the fallback DSMC's has a documented default in the MPC laws
    FB = {'fallback_dsmc': gain_set('tuned', 'dsmc')}
    c = PSMC(P, 0.01, whole('psmc', dict(FB)))
    assert c.Ws == pytest.approx(np.ones(6)) and c.Wt == pytest.approx(10 * np.ones(6))
    assert c.band_on is True and c.band_penalty == 1000.0 and c.band_tol == 1e-6 and c.eta == 0.05
    assert c.band_active_total == 0
    # Wt defaults to 10 Ws
    assert PSMC(P, 0.01, whole('psmc', {**FB, 'Ws': [2.0] * 6})).Wt == pytest.approx(20 * np.ones(6))
    g = PSMC(P, 0.01, whole('psmc', {**FB, 'terminal_band': False, 'eta': 0.2, 'band_tol': 1e-3, 'band_penalty': 5.0}))
    assert g.band_on is False and g.eta == 0.2 and g.band_tol == 1e-3 and g.band_penalty == 5.0
    # eta is the pseudo-sign width of the psign reaching law
    p = PSMC(P, 0.01, whole('psmc', {**FB, 'reaching_law': 'psign', 'eta': 0.2}))
    s0 = np.array([0.1, -0.3, 0.0, 0.5, 1.0, -2.0])
    assert p.reference_surfaces(s0)[1] == pytest.approx(
        (1 - 0.01 * p.sigma) * s0 - 0.01 * p.mu * s0 / (np.abs(s0) + 0.2))
    for bad, msg in (({'lambda': [0.0] + [1.0] * 5}, r"gain 'lambda' must be > 0"),
                     ({'eta': 0.0}, r"gain 'eta' must be finite and > 0"),
                     ({'band_tol': 0.0}, r"gain 'band_tol' must be finite and > 0"),
                     ({'prediction_step': 0.05, 'sigma': [20.0] + [1.0] * 5}, 'h sigma < 1'),
                     # linear law: |1 - h (sigma + mu)| < 1 (here exactly 1)
                     ({'prediction_step': 0.05, 'sigma': [10.0] * 6, 'mu': [30.0] * 6}, r"0 < h \(sigma \+ mu\) < 2")):
        with pytest.raises(ValueError, match=msg):
            PSMC(P, 0.01, whole('psmc', {**FB, **bad}))
    # h (sigma + mu) = 1.25
    PSMC(P, 0.01, whole('psmc', {**FB, 'prediction_step': 0.05, 'sigma': [5.0] * 6, 'mu': [20.0] * 6}))
    # the pseudo-sign law has no such bound
    PSMC(P, 0.01, whole('psmc', {**FB, 'prediction_step': 0.05, 'sigma': [10.0] * 6, 'mu': [30.0] * 6,
                                 'reaching_law': 'psign'}))


def test_ocp_names_carry_the_prediction_step():
    for cls, extra in ((NMPC, {'Q': NMPC_Q}), (PSMC, PSMC_G)):
        c = cls(P, 0.0125, whole(cls.name, dict(MPC_BASE, **extra, prediction_step=0.0125, integrator='euler')))
        assert c._ensure_ocp().name == f'{cls.name}_N15_h12p5ms_euler'

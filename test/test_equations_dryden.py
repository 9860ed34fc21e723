"""The Dryden wind against the MIL-F-8785C transfer functions written out here:
the state-space realisation's frequency response C (jw - A)^-1 B at chosen frequencies equals
sqrt(pi) H(jw) of model.md §5 in magnitude and phase (including the signs of H_q and H_r), the
discrete model's autocovariance equals the continuous one at every lag, and the envelope, the
gust-axes rotation and the mean wind follow their definitions by hand. Short records only: the
long statistical checks are in test_dryden.py.
"""
import math

import numpy as np
import pytest

from quad_psmc.core.wind import dryden as D
from quad_psmc.core.wind import spectra
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind

FT = 0.3048
KT = 1852.0 / 3600.0
OMEGAS = np.array([0.03, 0.4, 1.7, 9.0, 55.0])
CASES = [dict(altitude_m=2.0, w20='light', airspeed=2.0, v_min=1.0, span=0.5),
         dict(altitude_m=30.0, w20=12.0, airspeed=0.4, v_min=1.5, span=0.8),
         dict(altitude_m=8.0, w20='severe', airspeed=20.0, v_min=1.0, span=0.3)]


def mil_f_8785c(altitude_m, w20, airspeed, v_min, span):
    """Scales (m), intensities (m/s), V and span by the MIL-F-8785C low-altitude formulas."""
    w20 = {'light': 15 * KT, 'moderate': 30 * KT, 'severe': 45 * KT}.get(w20, w20)
    h = max(altitude_m / FT, 10.0)
    d = 0.177 + 0.000823 * h
    L_uv, L_w = h / d**1.2 * FT, h * FT
    s_w = 0.1 * w20
    s_uv = s_w / d**0.4
    return dict(L_u=L_uv, L_v=L_uv, L_w=L_w, s_u=s_uv, s_v=s_uv, s_w=s_w, V=max(airspeed, v_min), b=span)


def spec5_transfer_functions(k, s):
    """H_u, H_v, H_w, H_p, H_q, H_r of model.md §5 at the complex frequency s."""
    V, b = k['V'], k['b']
    Hu = k['s_u'] * math.sqrt(2 * k['L_u'] / (math.pi * V)) / (1 + k['L_u'] / V * s)
    Hv = k['s_v'] * math.sqrt(k['L_v'] / (math.pi * V)) * (1 + math.sqrt(3) * k['L_v'] / V * s) / (
        1 + k['L_v'] / V * s)**2
    Hw = k['s_w'] * math.sqrt(k['L_w'] / (math.pi * V)) * (1 + math.sqrt(3) * k['L_w'] / V * s) / (
        1 + k['L_w'] / V * s)**2
    Hp = k['s_w'] * math.sqrt(0.8 / V) * (math.pi / (4 * b))**(1 / 6) / (k['L_w']**(1 / 3) * (
        1 + 4 * b / (math.pi * V) * s))
    Hq = -(s / V) / (1 + 4 * b / (math.pi * V) * s) * Hw      # pitch gust: minus (model.md §5's upper sign)
    Hr = +(s / V) / (1 + 3 * b / (math.pi * V) * s) * Hv      # yaw gust: plus
    return Hu, Hv, Hw, Hp, Hq, Hr


@pytest.mark.parametrize('case', CASES)
def test_state_space_frequency_response_is_spec5(case):
    p = DrydenParams(**case)
    A, B, C, _ = D.continuous_model(p)
    k = mil_f_8785c(**case)
    #: output -> the unit white noise that drives it (u, v, w, p independent; q from w, r from v)
    noise_of = {0: 0, 1: 1, 2: 2, 3: 3, 4: 2, 5: 1}
    for w in OMEGAS:
        G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B)
        Hs = spec5_transfer_functions(k, 1j * w)
        for out, H in enumerate(Hs):
            # unit-intensity noise and one-sided PSDs in omega: the input matrix carries sqrt(pi)
            assert G[out, noise_of[out]] == pytest.approx(math.sqrt(math.pi) * H, rel=1e-9, abs=1e-15), (out, w)
            others = [j for j in range(4) if j != noise_of[out]]
            assert np.abs(G[out, others]).max() < 1e-12 * max(1.0, abs(H))


@pytest.mark.parametrize('case', CASES)
def test_analytic_psd_and_variance_are_the_squared_transfer_functions(case):
    p = DrydenParams(**case)
    k = mil_f_8785c(**case)
    for comp, H in zip(D.COMPONENTS, zip(*[spec5_transfer_functions(k, 1j * w) for w in OMEGAS])):
        assert spectra.analytic_psd(comp, OMEGAS, p) == pytest.approx(np.abs(np.array(H))**2, rel=1e-10)
    for comp, sigma in (('u', k['s_u']), ('v', k['s_v']), ('w', k['s_w'])):
        assert D.analytic_variance(comp, p) == pytest.approx(sigma**2, rel=1e-9)
    assert DrydenWind(p).sigmas['u'] == pytest.approx(k['s_u'], rel=1e-9)
    consts = DrydenWind(p).consts
    for key in ('L_u', 'L_v', 'L_w', 'V'):
        assert consts[key] == pytest.approx(k[key], rel=1e-12)
    assert consts['sigma_u'] == pytest.approx(k['s_u']) and consts['sigma_w'] == pytest.approx(k['s_w'])
    with pytest.raises(ValueError, match='component'):
        spectra.analytic_psd('x', OMEGAS, p)


@pytest.mark.parametrize('case', CASES)
def test_discrete_autocovariance_is_the_continuous_one(case):
    """C Phi^k P C^T at lag k dt = sigma^2 rho(V k dt) of the frozen-turbulence field."""
    p = DrydenParams(**case, dt=0.05)
    Phi, Qd, P, C = D.discrete_model(p)
    k = mil_f_8785c(**case)
    V = k['V']
    Pk = P.copy()
    for lag in range(0, 60):
        tau = lag * p.dt
        cov = C @ Pk @ C.T
        xu, xv, xw = V * tau / k['L_u'], V * tau / k['L_v'], V * tau / k['L_w']
        assert cov[0, 0] == pytest.approx(k['s_u']**2 * math.exp(-xu), rel=1e-8, abs=1e-14)
        assert cov[1, 1] == pytest.approx(k['s_v']**2 * (1 - xv / 2) * math.exp(-xv), rel=1e-8, abs=1e-14)
        assert cov[2, 2] == pytest.approx(k['s_w']**2 * (1 - xw / 2) * math.exp(-xw), rel=1e-8, abs=1e-14)
        assert abs(cov[0, 1]) < 1e-14 and abs(cov[0, 2]) < 1e-14 and abs(cov[1, 2]) < 1e-14
        Pk = Phi @ Pk
    assert np.abs(Phi @ P @ Phi.T + Qd - P).max() <= 1e-10 * np.abs(P).max()
    # the normalised autocorrelation helper gives the same curves
    tau = np.array([0.0, 0.3, 2.0])
    assert spectra.analytic_autocorrelation('u', tau, p) == pytest.approx(np.exp(-V * tau / k['L_u']))
    x = V * tau / k['L_w']
    assert spectra.analytic_autocorrelation('w', -tau, p) == pytest.approx((1 - x / 2) * np.exp(-x))
    x = V * tau / k['L_v']
    assert spectra.analytic_autocorrelation('v', tau, p) == pytest.approx((1 - x / 2) * np.exp(-x))
    with pytest.raises(ValueError, match='component'):
        spectra.analytic_autocorrelation('p', tau, p)


def test_realisation_shapes_and_defaults():
    A, B, C, k = D.continuous_model(DrydenParams())
    assert A.shape == (8, 8) and B.shape == (8, 4) and C.shape == (6, 8)    # 8 states, 4 noises, 6 outputs
    default = mil_f_8785c(**{f: getattr(DrydenParams(), f) for f in ('altitude_m', 'w20', 'airspeed', 'v_min',
                                                                      'span')})
    assert D.analytic_variance('u') == pytest.approx(default['s_u']**2, rel=1e-9)
    w = np.array([0.5, 3.0])
    Hu = spec5_transfer_functions(default, 1j * w)[0]
    assert spectra.analytic_psd('u', w) == pytest.approx(np.abs(Hu)**2, rel=1e-10)
    assert spectra.analytic_autocorrelation('u', np.array([1.0])) == pytest.approx(
        [math.exp(-default['V'] / default['L_u'])])
    assert DrydenWind().consts['L_u'] == pytest.approx(default['L_u'])


def test_generator_is_the_exact_recursion():
    """x[0] ~ N(0, P), x[k+1] = Phi x[k] + L_q n[k], y = C x: reproduced from the seed by hand (past
    the 256-sample refill boundary), with the Cholesky factors of P and Q_d computed here."""
    p = DrydenParams(w20='moderate', airspeed=3.0, seed=11)
    Phi, Qd, P, C = D.discrete_model(p)
    rng = np.random.Generator(np.random.PCG64(11))
    x = np.linalg.cholesky(0.5 * (P + P.T)) @ rng.standard_normal(8)
    Lq = np.linalg.cholesky(0.5 * (Qd + Qd.T))
    want = []
    for _chunk in range(2):
        noise = rng.standard_normal((256, 8)) @ Lq.T
        for i in range(256):
            want.append(C @ x)
            x = Phi @ x + noise[i]
    got = DrydenWind(p).raw_sample(300)
    assert got == pytest.approx(np.array(want[:300]), rel=1e-9, abs=1e-12)
    w = DrydenWind(p)
    assert w.sample(0).shape == (0, 6) and w.raw_sample(0).shape == (0, 6) and w.t == 0.0
    with pytest.raises(ValueError, match='n: must be >= 0'):
        w.sample(-1)


def test_matrix_square_root_of_a_singular_covariance():
    P = np.array([[4.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 9.0]])   # rank 2: Cholesky fails
    L = D._psd_sqrt(P)
    assert L @ L.T == pytest.approx(P, abs=1e-12)
    N = np.diag([4.0, 9.0, -1e-14])                                     # rounding made it slightly indefinite
    L = D._psd_sqrt(N)
    assert np.all(np.isfinite(L)) and L @ L.T == pytest.approx(np.diag([4.0, 9.0, 0.0]), abs=1e-12)
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    L = D._psd_sqrt(Q)
    assert L @ L.T == pytest.approx(Q, abs=1e-14) and L[0, 1] == 0.0   # the Cholesky factor


@pytest.mark.parametrize('shape', ['smooth', 'linear'])
def test_envelope_hand_values(shape):
    w = DrydenWind(DrydenParams(t_on=10.0, t_off=30.0, ramp_time=2.0, ramp_shape=shape))
    ramp = (lambda x: x * x * (3 - 2 * x)) if shape == 'smooth' else (lambda x: x)
    for t, x in ((10.0, 0.0), (10.5, 0.25), (11.0, 0.5), (11.7, 0.85), (12.0, 1.0), (20.0, 1.0),
                 (28.0, 1.0), (29.0, 0.5), (29.5, 0.25), (30.0, 0.0)):
        assert w.envelope(t) == pytest.approx(ramp(x), abs=1e-12), t
    assert w.envelope(9.999) == 0.0 and w.envelope(30.001) == 0.0 and w.envelope(-1.0) == 0.0
    # a ramp longer than half the window is clipped to half of it
    short = DrydenWind(DrydenParams(t_on=0.0, t_off=1.0, ramp_time=5.0, ramp_shape=shape))
    assert short.envelope(0.25) == pytest.approx(ramp(0.5)) and short.envelope(0.5) == pytest.approx(1.0)
    late = DrydenWind(DrydenParams(t_on=10.0, t_off=11.0, ramp_time=5.0, ramp_shape=shape))   # ramps of 0.5 s
    assert late.envelope(10.25) == pytest.approx(ramp(0.5)) and late.envelope(10.5) == pytest.approx(1.0)
    assert DrydenWind(DrydenParams(t_on=1.0, t_off=2.0, ramp_time=0.0)).envelope(1.0) == 1.0


@pytest.mark.parametrize('mean_always', [False, True])
def test_world_gusts_are_the_rotated_raw_gusts_plus_the_mean(mean_always):
    p = DrydenParams(w20='moderate', t_on=0.5, t_off=2.0, ramp_time=0.3, mean_speed=3.0,
                     mean_direction_deg=30.0, mean_always=mean_always, seed=5)
    n = 250
    raw = DrydenWind(p).raw_sample(n)
    wind = DrydenWind(p)
    steps = np.array([wind.step() for _ in range(n)])
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    mean = np.array([3.0 * c, 3.0 * s, 0, 0, 0, 0])
    for k in (0, 49, 50, 60, 100, 180, 199, 200, 249):
        e = wind.envelope(k * p.dt)
        g = raw[k]
        rotated = np.array([c * g[0] - s * g[1], s * g[0] + c * g[1], g[2], g[3], g[4], g[5]])
        expect = e * rotated + (mean if mean_always else e * mean)
        assert steps[k] == pytest.approx(expect, abs=1e-12), k
    assert wind.t == pytest.approx(n * p.dt)
    wind.reset()
    assert wind.t == 0.0 and np.array_equal(wind.sample(n), steps)


def test_w20_presets_and_numbers():
    assert D._resolve_w20(' Moderate ') == pytest.approx(30 * KT)
    assert D._resolve_w20('12.5') == 12.5 and D._resolve_w20(3) == 3.0
    assert D._resolve_w20(0) == 0.0 and D._resolve_w20(0.5) == 0.5          # calm and light air are valid
    for bad in ('gale', -1.0, True, None, float('nan')):
        with pytest.raises(ValueError, match=r"^w20: .*(allowed: |expected |\()'light', 'moderate', 'severe' or a "
                                             r"number >= 0 \(m/s\)($|,|\))"):
            D._resolve_w20(bad)
    with pytest.raises(ValueError, match=r'^wind.w20: '):
        D._resolve_w20('gale', key='wind.w20')
    assert DrydenParams(airspeed=0.2, v_min=0.7).V == 0.7 and DrydenParams(airspeed=3.0).V == 3.0


def test_standard_error_of_the_std_uses_the_given_parameters():
    """For u: 0.5 sqrt(2 pi int Phi^2 / (sigma^4 T)) = sqrt(L_u / (2 V T)), whatever the intensity."""
    for w20 in ('light', 'severe'):
        p = DrydenParams(w20=w20, airspeed=4.0, altitude_m=10.0)
        k = mil_f_8785c(10.0, w20, 4.0, 1.0, 0.5)
        assert spectra.std_standard_error('u', p, 500.0) == pytest.approx(
            math.sqrt(k['L_u'] / (2 * 4.0 * 500.0)), rel=1e-6)

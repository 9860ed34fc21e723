"""Statistical and API tests of the discrete Dryden wind (quad_psmc.core.wind.dryden, docs/model.md §5).

Statistics are checked on long seeded records at a *fast* configuration (V = 25 m/s, so the
correlation time L_u/V = 0.92 s is short and 10^4 s of data holds ~10^4 correlation times).
The discretisation is exact for every dt (tested deterministically below), so this choice does
not hide discretisation errors; the default configuration is checked by the exactness tests and
by an ensemble over seeds. Tolerances are stated next to each check (about 4 standard errors).
"""
from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from scipy import signal

from quad_psmc.cli import dryden as dryden_cli
from quad_psmc.core.wind import dryden as D
from quad_psmc.core.wind import spectra
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind

FAST = dict(altitude_m=3.048, w20='moderate', airspeed=25.0, dt=0.02, span=0.5)
N_FAST = 500_000  # 10^4 s
SLOW = dict(FAST, dt=0.2)  # for the lowest PSD bands of u, v (aliasing < 0.5 % there)
N_SLOW = 300_000  # 6 10^4 s


@pytest.fixture(scope='module')
def fast():
    p = DrydenParams(**FAST, seed=12345)
    return p, DrydenWind(p).raw_sample(N_FAST)


@pytest.fixture(scope='module')
def slow():
    p = DrydenParams(**SLOW, seed=777)
    return p, DrydenWind(p).raw_sample(N_SLOW)


# ------------------------------------------------------------------------------------------
# formulas
# ------------------------------------------------------------------------------------------
def test_scales_and_sigmas_hand_computed():
    # h = 10 ft: d = 0.177 + 0.000823*10 = 0.18523; L_u = 10 / d^1.2 = 75.639 ft; 1/d^0.4 = 1.96298
    s = D.dryden_scales(10 * 0.3048)
    assert s['h_ft'] == pytest.approx(10.0)
    assert s['L_w'] == pytest.approx(3.048, rel=1e-12)
    assert s['L_u'] == pytest.approx(75.6391 * 0.3048, rel=1e-5)
    assert s['L_v'] == s['L_u']
    sg = D.dryden_sigmas(10 * 0.3048, 'moderate')  # 30 kt = 15.4333 m/s
    assert sg['sigma_w'] == pytest.approx(1.543333, rel=1e-5)
    assert sg['sigma_u'] == pytest.approx(1.543333 * 1.962978, rel=1e-5)
    assert sg['sigma_v'] == sg['sigma_u']
    # h = 50 ft: d = 0.21815; L_u = 310.788 ft = 94.728 m; 1/d^0.4 = 1.838645
    s = D.dryden_scales(50 * 0.3048)
    assert s['L_u'] == pytest.approx(94.7281, rel=1e-5)
    assert s['L_w'] == pytest.approx(50 * 0.3048)
    sg = D.dryden_sigmas(50 * 0.3048, 10.0)
    assert sg['sigma_w'] == pytest.approx(1.0)
    assert sg['sigma_u'] == pytest.approx(1.838645, rel=1e-5)
    # clipping below 10 ft and presets
    assert D.dryden_scales(0.0) == D.dryden_scales(3.048)
    assert D.dryden_sigmas(1.0, 'light')['sigma_w'] == pytest.approx(0.1 * 15 * 1852 / 3600)
    assert D.dryden_sigmas(1.0, 'severe')['sigma_w'] == pytest.approx(0.1 * 45 * 1852 / 3600)


def test_std_standard_error_formula():
    p = DrydenParams(airspeed=3.0)
    k = DrydenWind(p).consts
    assert spectra.std_standard_error('u', p, 1000.0) == pytest.approx(
        math.sqrt(k['L_u'] / (2 * 3.0 * 1000.0)), rel=1e-5)
    # v, w: int rho^2 = 0.625 L / V
    assert spectra.std_standard_error('w', p, 1000.0) == pytest.approx(
        math.sqrt(0.625 * k['L_w'] / (2 * 3.0 * 1000.0)), rel=1e-5)


@pytest.mark.parametrize('dt', [1e-4, 0.001, 0.01, 0.1, 1.0])
@pytest.mark.parametrize('airspeed', [0.0, 2.0, 25.0, 100.0])
def test_discretisation_is_exact(dt, airspeed):
    """Phi = expm(A dt) and the discrete stationary covariance equals the continuous one."""
    p = DrydenParams(airspeed=airspeed, dt=dt, w20='moderate')
    A, B, C, k = D.continuous_model(p)
    Phi, Qd, P, C2 = D.discrete_model(p)
    assert np.allclose(Phi, scipy.linalg.expm(A * dt), rtol=0, atol=1e-13)
    if dt in (0.01, 0.1):  # Qd against direct quadrature of e^{As} B B^T e^{A^T s} over [0, dt]
        def integrand(s):
            E = scipy.linalg.expm(A * s) @ B
            return E @ E.T
        Q_num = scipy.integrate.quad_vec(integrand, 0.0, dt, epsrel=1e-11, epsabs=0)[0]
        assert np.abs(Qd - Q_num).max() <= 1e-8 * np.abs(Q_num).max()
    # exact stationarity: P = Phi P Phi^T + Qd (the output variance does not drift with k)
    assert np.abs(Phi @ P @ Phi.T + Qd - P).max() <= 1e-10 * np.abs(P).max()
    assert np.all(np.linalg.eigvalsh(Qd) > -1e-12 * np.abs(Qd).max())
    var = np.diag(C @ P @ C.T)
    assert var[:3] == pytest.approx([k['sigma_u'] ** 2, k['sigma_v'] ** 2, k['sigma_w'] ** 2], rel=1e-9)
    assert k['V'] == max(airspeed, p.v_min)


def test_analytic_psd_matches_spec_formulas():
    """analytic_psd == the docs/model.md §5 / MIL-F-8785C formulas written out independently here."""
    p = DrydenParams(altitude_m=20.0, w20=12.0, airspeed=0.3, v_min=1.5, span=0.5)
    V, b = 1.5, 0.5  # airspeed below v_min -> V = v_min
    sc, sg = D.dryden_scales(20.0), D.dryden_sigmas(20.0, 12.0)
    Lu, Lw, su, sw = sc['L_u'], sc['L_w'], sg['sigma_u'], sg['sigma_w']
    w = np.array([0.0, 0.01, 0.3, 1.0, 4.0, 30.0])
    phi_u = su ** 2 * 2 * Lu / (math.pi * V) / (1 + (Lu * w / V) ** 2)
    phi_v = su ** 2 * Lu / (math.pi * V) * (1 + 3 * (Lu * w / V) ** 2) / (1 + (Lu * w / V) ** 2) ** 2
    phi_w = sw ** 2 * Lw / (math.pi * V) * (1 + 3 * (Lw * w / V) ** 2) / (1 + (Lw * w / V) ** 2) ** 2
    phi_p = sw ** 2 * 0.8 / V * (math.pi / (4 * b)) ** (1 / 3) / Lw ** (2 / 3) / (1 + (4 * b * w / (math.pi * V)) ** 2)
    phi_q = (w / V) ** 2 / (1 + (4 * b * w / (math.pi * V)) ** 2) * phi_w
    phi_r = (w / V) ** 2 / (1 + (3 * b * w / (math.pi * V)) ** 2) * phi_v
    for c, ref in zip(D.COMPONENTS, (phi_u, phi_v, phi_w, phi_p, phi_q, phi_r)):
        assert np.allclose(spectra.analytic_psd(c, w, p), ref, rtol=1e-12, atol=0), c


@pytest.mark.parametrize('comp', D.COMPONENTS)
def test_analytic_variance_equals_integral_of_analytic_psd(comp):
    """Lyapunov variance of the state-space realisation == integral of the MIL-F-8785C |H|^2."""
    p = DrydenParams(w20='moderate', airspeed=5.0)
    f = lambda w: float(spectra.analytic_psd(comp, w, p))  # noqa: E731
    total = sum(scipy.integrate.quad(f, a, b, limit=200)[0] for a, b in
                zip([0, 1e-3, 1e-1, 1, 10, 100], [1e-3, 1e-1, 1, 10, 100, np.inf]))
    assert D.analytic_variance(comp, p) == pytest.approx(total, rel=1e-6)
    if comp == 'p':
        k = D.DrydenWind(p).consts
        b = p.span
        closed = (k['sigma_w'] ** 2 * 0.8 * (math.pi / (4 * b)) ** (1 / 3) * k['L_w'] ** (-2 / 3)
                  * math.pi ** 2 / (8 * b))
        assert D.analytic_variance('p', p) == pytest.approx(closed, rel=1e-9)


# ------------------------------------------------------------------------------------------
# statistics of long records
# ------------------------------------------------------------------------------------------
def test_std_matches_sigma(fast):
    """std within 3 % (u, v, w: of sigma; p, q, r: of the analytic std of their filters).

    Standard error of the std over 10^4 s: ~0.7 % for u (L_u/V = 0.92 s), less for the others.
    """
    p, Y = fast
    ratios = {c: np.std(Y[:, i]) / math.sqrt(D.analytic_variance(c, p)) for i, c in enumerate(D.COMPONENTS)}
    print('std ratios', {c: round(float(r), 4) for c, r in ratios.items()})
    for c, ratio in ratios.items():
        assert abs(ratio - 1) < 0.03, (c, ratio)
    sg = D.dryden_sigmas(p.altitude_m, p.w20)
    assert np.std(Y[:, 0]) / sg['sigma_u'] == pytest.approx(1, abs=0.03)
    assert np.std(Y[:, 2]) / sg['sigma_w'] == pytest.approx(1, abs=0.03)
    assert np.abs(Y.mean(axis=0) / np.std(Y, axis=0)).max() < 0.05


def test_cross_covariances(fast):
    """Correlation matrix matches C P C^T (q <- w: -0.49, r <- v: +0.17, rest 0) within 0.03."""
    p, Y = fast
    _, _, P, C = D.discrete_model(p)
    S = C @ P @ C.T
    d = np.sqrt(np.diag(S))
    R_th = S / np.outer(d, d)
    R = np.corrcoef(Y.T)
    print(f'corr max |R - R_th| {np.abs(R - R_th).max():.4f}, rho(q,w) {R[2, 4]:.3f} (th {R_th[2, 4]:.3f}),'
          f' rho(r,v) {R[1, 5]:.3f} (th {R_th[1, 5]:.3f})')
    assert np.abs(R - R_th).max() < 0.03
    assert R_th[2, 4] < -0.4 and R_th[1, 5] > 0.1


@pytest.mark.parametrize('comp', ['u', 'v', 'w'])
def test_autocorrelation(fast, comp):
    """Normalised ACF vs exp(-V tau/L_u) (u) and (1 - V tau/2L) exp(-V tau/L) (v, w) at
    tau = 0.25, 0.5, 1, 2 L/V; absolute tolerance 0.05 (standard error <= ~0.013)."""
    p, Y = fast
    i = D.COMPONENTS.index(comp)
    k = DrydenWind(p).consts
    y = Y[:, i] - Y[:, i].mean()
    var = np.mean(y * y)
    lags = np.round(np.array([0.25, 0.5, 1.0, 2.0]) * k['L_' + comp] / k['V'] / p.dt).astype(int)
    est = np.array([np.mean(y[:-m] * y[m:]) / var for m in lags])
    th = spectra.analytic_autocorrelation(comp, lags * p.dt, p)
    print(f'acf {comp} est-theory', np.round(est - th, 4))
    assert np.abs(est - th).max() < 0.05, (est, th)


def _band_errors(f, S, S_th, edges):
    errs = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (f >= a) & (f < b)
        assert m.sum() >= 3
        errs.append(S[m].mean() / S_th[m].mean() - 1.0)
    return np.array(errs)


def _corner_hz(comp, p):
    k = DrydenWind(p).consts
    return k['V'] / k['L_' + comp] / (2 * math.pi)


@pytest.mark.parametrize('comp', ['u', 'v', 'w'])
def test_psd_linear(fast, slow, comp):
    """Welch PSD vs 2 pi Phi(2 pi f) (Phi = one-sided MIL-F-8785C PSD in omega) from 0.02 V/L
    to 5 Hz: every log band within +-25 %, mean |error| over bands < 8 %. Bands stop at fs/10 of
    each record, where aliasing of the continuous spectrum adds < 3.5 %."""
    i = D.COMPONENTS.index(comp)
    errs = []
    p, Y = fast
    fs = 1 / p.dt
    fc = _corner_hz(comp, p)
    f, S = signal.welch(Y[:, i], fs=fs, nperseg=2 ** 14)
    S_th = 2 * np.pi * spectra.analytic_psd(comp, 2 * np.pi * f, p)
    f_lo = 0.02 * fc if comp == 'w' else 0.2 * fc
    errs.append(_band_errors(f, S, S_th, np.geomspace(f_lo, fs / 10, 12 if comp == 'w' else 10)))
    if comp != 'w':  # 0.02 .. 0.2 V/L from the coarse, longer record
        p, Y = slow
        f, S = signal.welch(Y[:, i], fs=1 / p.dt, nperseg=2 ** 13)
        S_th = 2 * np.pi * spectra.analytic_psd(comp, 2 * np.pi * f, p)
        errs.append(_band_errors(f, S, S_th, np.geomspace(0.02 * fc, 0.2 * fc, 4)))
    errs = np.concatenate(errs)
    print(f'psd {comp}: {len(errs)} bands, max |err| {np.abs(errs).max():.3f}, mean |err| {np.abs(errs).mean():.3f}')
    assert np.abs(errs).max() < 0.25, np.round(errs, 3)
    assert np.abs(errs).mean() < 0.08, np.round(errs, 3)


def _aliased_psd(comp, f, p, m_max=400):
    """One-sided per-Hz PSD of the *sampled* continuous process: sum over aliases m fs."""
    fs = 1 / p.dt
    out = np.zeros_like(f)
    for m in np.array_split(np.arange(-m_max, m_max + 1), 8):
        ff = np.abs(f[:, None] + m[None, :] * fs)
        out += (2 * np.pi * spectra.analytic_psd(comp, 2 * np.pi * ff, p)).sum(axis=1)
    return out


@pytest.mark.parametrize('comp', ['p', 'q', 'r'])
def test_psd_angular(fast, comp):
    """p, q, r have power above Nyquist at V = 25 m/s (corners ~6-8 Hz, fs = 50 Hz); exact
    sampling then aliases it, so compare with the folded analytic PSD from 0.05 Hz to 0.45 fs:
    every band within +-25 %, mean |error| < 8 %."""
    p, Y = fast
    i = D.COMPONENTS.index(comp)
    fs = 1 / p.dt
    f, S = signal.welch(Y[:, i], fs=fs, nperseg=2 ** 14)
    sel = (f >= 0.05) & (f < 0.45 * fs)
    f, S = f[sel], S[sel]
    errs = _band_errors(f, S, _aliased_psd(comp, f, p), np.geomspace(0.05, 0.45 * fs, 12))
    print(f'psd {comp}: {len(errs)} bands, max |err| {np.abs(errs).max():.3f}, mean |err| {np.abs(errs).mean():.3f}')
    assert np.abs(errs).max() < 0.25, np.round(errs, 3)
    assert np.abs(errs).mean() < 0.08, np.round(errs, 3)


def test_stationary_from_t0_default_params():
    """Ensemble over 2000 seeds at the default (hover-ish) configuration: the std at t = 0 and
    at t = 1 s equals the analytic std within 6 % (standard error 1.6 %)."""
    base = DrydenParams()
    sig = np.array([math.sqrt(D.analytic_variance(c, base)) for c in D.COMPONENTS])
    y0, y1 = [], []
    for seed in range(2000):
        r = DrydenWind(DrydenParams(seed=seed)).raw_sample(101)
        y0.append(r[0])
        y1.append(r[100])
    for y in (np.array(y0), np.array(y1)):
        r = np.std(y, axis=0) / sig
        print('ensemble std ratios', np.round(r, 4))
        assert np.abs(r - 1).max() < 0.06


# ------------------------------------------------------------------------------------------
# determinism, API, envelope
# ------------------------------------------------------------------------------------------
def test_same_seed_bit_identical_and_step_equals_sample():
    p = DrydenParams(w20='moderate', t_on=1.0, t_off=20.0, mean_speed=3.0, mean_direction_deg=30.0, seed=42)
    a = DrydenWind(p).sample(3000)
    b = DrydenWind(p).sample(3000)
    assert np.array_equal(a, b)
    w = DrydenWind(p)
    steps = np.array([w.step() for _ in range(3000)])
    assert np.array_equal(steps, a)
    assert w.t == pytest.approx(30.0)
    w.reset()
    assert w.t == 0.0
    # interleaving step() and sample() across chunk boundaries gives the same sequence
    parts = [w.step()[None, :], w.sample(700), w.step()[None, :], w.sample(1000), w.sample(1298)]
    assert np.array_equal(np.vstack(parts), a)
    w.reset()
    assert np.array_equal(w.raw_sample(3000), DrydenWind(p).raw_sample(3000))


def test_different_seeds_independent():
    """Cross-correlation between seeds 1 and 2 over 2000 s (fast config) below 0.1 (std ~0.02)."""
    a = DrydenWind(DrydenParams(**FAST, seed=1)).raw_sample(100_000)
    b = DrydenWind(DrydenParams(**FAST, seed=2)).raw_sample(100_000)
    assert not np.array_equal(a, b)
    rho = [np.corrcoef(a[:, i], b[:, i])[0, 1] for i in range(6)]
    print('seed 1 vs 2 correlation', np.round(rho, 4))
    assert np.abs(rho).max() < 0.1


@pytest.mark.parametrize('shape', ['smooth', 'linear'])
def test_envelope_and_rotation(shape):
    p = DrydenParams(w20='moderate', t_on=10.0, t_off=30.0, ramp_time=1.0, ramp_shape=shape,
                     mean_speed=2.0, mean_direction_deg=90.0, seed=3)
    n = 4000  # 40 s
    out = DrydenWind(p).sample(n)
    raw = DrydenWind(p).raw_sample(n)
    t = np.arange(n) * p.dt
    env = np.array([DrydenWind(p).envelope(x) for x in t])
    outside = (t < 10.0) | (t > 30.0)
    inside = (t >= 11.0) & (t <= 29.0)
    assert np.all(out[outside] == 0.0)
    assert np.all(env[outside] == 0.0) and np.all(env[inside] == 1.0)
    up = (t >= 10.0) & (t <= 11.0)
    down = (t >= 29.0) & (t <= 30.0)
    assert np.all(np.diff(env[up]) >= 0) and np.all(np.diff(env[down]) <= 0)
    assert env[up][0] == 0.0 and env[up][-1] == 1.0 and 0 < env[up][50] < 1
    # direction 90 deg: gust-axis u points North, v (left) points West; mean wind (0, 2, 0)
    expect = env[:, None] * np.column_stack([-raw[:, 1], raw[:, 0], raw[:, 2], raw[:, 3:]])
    expect[:, 1] += env * 2.0
    assert np.allclose(out, expect, rtol=0, atol=1e-12)


def test_mean_always():
    p = DrydenParams(t_on=5.0, t_off=6.0, mean_speed=4.0, mean_direction_deg=0.0, mean_always=True)
    out = DrydenWind(p).sample(1000)
    assert np.array_equal(out[0], np.array([4.0, 0, 0, 0, 0, 0]))
    assert np.array_equal(out[-1], np.array([4.0, 0, 0, 0, 0, 0]))


def test_from_dict_and_errors():
    p = DrydenParams.from_dict({'w20': 'severe', 'altitude_m': 5, 'seed': 7, 't_off': float('inf')})
    assert p.w20 == pytest.approx(45 * 1852 / 3600) and p.seed == 7 and p.t_off == math.inf
    assert DrydenParams.from_dict({}) == DrydenParams()
    cases = [
        ({'w21': 3.0}, ["'w21'", 'allowed', 'w20']),
        ({'dt': -0.01}, ['dt', '> 0']),
        ({'altitude_m': -1.0}, ['altitude_m', '>= 0']),
        ({'w20': 'strong'}, ['w20', "'strong'", 'light', 'moderate', 'severe']),
        ({'w20': -3.0}, ['w20', '>= 0']),
        ({'airspeed': float('nan')}, ['airspeed', 'finite']),
        ({'mean_speed': float('inf')}, ['mean_speed', 'finite']),
        ({'t_on': 5.0, 't_off': 4.0}, ['t_off', 't_on']),
        ({'seed': -1}, ['seed', 'integer']),
        ({'span': 'big'}, ['span', 'number']),
        ({'ramp_shape': 'cubic'}, ['ramp_shape', 'smooth', 'linear']),
    ]
    for d, words in cases:
        with pytest.raises(ValueError) as exc:
            DrydenParams.from_dict(d)
        msg = str(exc.value)
        assert '\n' not in msg
        for word in words:
            assert word in msg, (d, msg)
    with pytest.raises(ValueError, match='mapping'):
        DrydenParams.from_dict([1, 2])


def test_step_cost():
    """Average step() cost; the ROS node calls it at 100 Hz. Bound is loose for busy CI hosts."""
    w = DrydenWind(DrydenParams(w20='moderate', t_on=0.0, t_off=1e6, mean_speed=1.0))
    for _ in range(1000):
        w.step()
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        w.step()
    us = (time.perf_counter() - t0) / n * 1e6
    print(f'step() {us:.2f} us')
    assert us < 100.0


def test_write_sample_and_cli(tmp_path, capsys):
    p = DrydenParams(seed=5, t_on=1.0, t_off=5.0)
    csv = dryden_cli.write_sample(tmp_path / 'w.csv', p, 10.0)
    data = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert Path(csv).read_text().splitlines()[0] == 't,u,v,w,p,q,r'
    assert data.shape == (1000, 7)
    assert np.allclose(data[:, 1:], DrydenWind(p).sample(1000), rtol=1e-8, atol=1e-12)
    npz = np.load(dryden_cli.write_sample(tmp_path / 'w.npz', p, 10.0, raw=True))
    assert np.array_equal(npz['q'], DrydenWind(p).raw_sample(1000)[:, 4])

    rc = dryden_cli.main(['--duration', '60', '--seed', '1', '--w20', 'moderate', '--out', str(tmp_path / 'c.npz')])
    out = capsys.readouterr().out
    assert rc == 0 and 'ratio' in out and (tmp_path / 'c.npz').exists()
    for bad in (['--w20', 'strong'], ['--duration', 'abc'], ['--dt', '-1'], ['--bogus']):
        rc = dryden_cli.main(bad)
        err = capsys.readouterr().err
        assert rc == 2, bad
        assert err.count('\n') == 1 and 'error' in err and 'Traceback' not in err, err


def test_cli_module_bad_arg_exit_code():
    env_path = str(Path(D.__file__).resolve().parents[3])
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.dryden', '--w20', 'hurricane'],
                       capture_output=True, text=True, env={'PYTHONPATH': env_path}, timeout=60)
    assert r.returncode == 2
    assert r.stderr.count('\n') == 1 and 'w20' in r.stderr and 'Traceback' not in r.stderr

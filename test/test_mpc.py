"""NMPC and PSMC (docs/model.md §4): the OCP (dynamics, bounds), solver agreement, the tuned sets in closed loop,
input bounds, the fallback chain, the solver cache and the paper sets' documented x-y failure.

Closed loops run in-process (simulation.run_closed_loop) with the preview sampled at the
controller's ``preview_step`` (what the controller node does), durations kept short.
"""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from quad_psmc.io.config import gain_set
from quad_psmc.controllers.base import Preview
from quad_psmc.controllers.nmpc import NMPC
from quad_psmc.controllers.ocp import flatness_attitude, numpy_step
from quad_psmc.controllers.psmc import PSMC, surfaces
from quad_psmc.core.model import QuadParams
from quad_psmc.core.simulation import run_closed_loop
from quad_psmc.core.trajectories import make_trajectory
from conftest import whole

P = QuadParams()
CLASSES = {'nmpc': NMPC, 'psmc': PSMC}
TUNED = {m: gain_set('tuned', m) for m in CLASSES}
PAPER = {m: gain_set('paper', m) for m in CLASSES}
CASE1_X0 = np.zeros(12)
CASE1_X0[[0, 2, 4]] = [1.0, -0.5, 0.5]
CASE1_X0[[6, 8, 10]] = np.radians([-15.0, 35.0, 40.0])


def PUSH(k, t):
    """0.2 N (x) and -0.1 N (y) on the vehicle for 2 s."""
    return {'force': (0.2, -0.1, 0.0)} if 1.0 <= t < 3.0 else {}


_CTRL = {}


def tuned(mode):
    """One warmed-up tuned controller per mode for the whole module (reset before each use)."""
    if mode not in _CTRL:
        # budget off: on a loaded test machine a late solve would add (harmless) fallbacks and
        # make the fallback counts below flaky; the budget has its own test
        c = CLASSES[mode](P, 0.01, whole(mode, dict(TUNED[mode], budget_ms=0.0)))
        c.warmup()
        _CTRL[mode] = c
    c = _CTRL[mode]
    c.reset()
    return c



def run(ctrl, kind, duration, **kw):
    return run_closed_loop(ctrl, make_trajectory(kind), duration, P, **kw)


def perturbed_problems(ctrl, n, seed=0):
    """(x, preview) pairs near a figure-8, with state perturbations (incl. large tilts)."""
    rng = np.random.default_rng(seed)
    traj = make_trajectory('figure8')
    scale = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.3, 0.1, 0.3, 0.1, 0.2])
    out = []
    for _ in range(n):
        ref = traj.preview(rng.uniform(0, 15), ctrl.horizon + 1, ctrl.preview_step)
        x = np.zeros(12)
        x[[0, 2, 4]], x[[1, 3, 5]] = ref.pos[0], ref.vel[0]
        out.append((x + rng.normal(0, 1, 12) * scale, ref))
    return out


# --------------------------------------------------------------------------------------------
# parameter sets and gain validation
# --------------------------------------------------------------------------------------------
def test_paper_sets_are_table2_verbatim():
    q = [0.5, 0.05, 0.5, 0.05, 60, 20, 20, 3, 20, 3, 65, 53.5]
    assert PAPER['nmpc']['Q'] == q and PAPER['nmpc']['H_scale'] == 10.0
    assert PAPER['nmpc']['R'] == [1, 1e-2, 1e-2, 1e-3] == PAPER['psmc']['R']
    assert PAPER['psmc']['lambda'] == [0.05, 0.05, 18.5, 10, 10, 11]
    assert PAPER['psmc']['mu'] == [0.85, 0.85, 0.005, 0.22, 0.22, 0.35]
    assert PAPER['psmc']['sigma'] == [1, 1, 1.5, 0.55, 0.55, 1.85]
    for m in CLASSES:
        assert PAPER[m]['horizon'] == 15 and PAPER[m]['prediction_step'] == 0.01
        assert PAPER[m]['solver'] == 'fatrop'   # converged: the paper's optimum (ipopt_paper: same commands)
    assert PAPER['nmpc']['integrator'] == 'rk4' and PAPER['psmc']['integrator'] == 'euler'
    c = NMPC(P, 0.01, whole('nmpc', PAPER['nmpc']))
    assert np.allclose(c.H, 10 * np.array(q))
    assert c.horizon == 15 and c.preview_step == 0.01


@pytest.mark.parametrize('mode', list(CLASSES))
@pytest.mark.parametrize('gains,match', [
    ({'bogus': 1}, r"unknown .* gain\(s\) \['bogus'\]; allowed: \["),
    ({'solver': 'snopt'}, r"gain 'solver' must be one of \['fatrop', 'ipopt', 'ipopt_paper'\]"),
    ({'R': [1.0, 2.0]}, r"gain 'R' needs 4 values, got 2"),
    ({'R': [1.0, -1.0, 0.0, 0.0]}, r"gain 'R' must be >= 0"),
    ({'horizon': 2.5}, r"gain 'horizon' must be an integer"),
    ({'prediction_step': 0.001}, r"gain 'prediction_step' must be >= the control period"),
    ({'integrator': 'rk45'}, r"gain 'integrator' must be one of \['rk4', 'euler'\]"),
    ({'compile': 'yes'}, r"gain 'compile' must be true or false"),
])
def test_bad_gains_give_one_line_errors(mode, gains, match):
    with pytest.raises(ValueError, match=match) as exc:
        CLASSES[mode](P, 0.01, whole(mode, gains))
    assert '\n' not in str(exc.value)


def test_specific_gain_errors():
    with pytest.raises(ValueError, match="gain 'Q' needs 12 values"):
        NMPC(P, 0.01, whole('nmpc', {'Q': [1.0] * 6}))
    with pytest.raises(ValueError, match="'H' and 'H_scale' are exclusive"):
        NMPC(P, 0.01, whole('nmpc', {'H': [1.0] * 12, 'H_scale': 2.0}))
    with pytest.raises(ValueError, match="gain 'sigma' must satisfy 0 <= h sigma < 1"):
        PSMC(P, 0.01, whole('psmc', {'prediction_step': 0.5, 'sigma': [3.0] * 6}))
    with pytest.raises(ValueError, match="gain 'reaching_law' must be one of"):
        PSMC(P, 0.01, whole('psmc', {'reaching_law': 'sign'}))
    with pytest.raises(ValueError, match="unknown nmpc gain"):
        NMPC(P, 0.01, whole('nmpc', {'lambda': [1.0] * 6}))   # a PSMC key


def test_preview_at_the_wrong_step_is_refused():
    c = tuned('nmpc')
    ref = make_trajectory('helix').preview(0.0, c.horizon + 1, 0.01)
    with pytest.raises(ValueError, match='preview_step = 0.05'):
        c.compute(np.zeros(12), ref)
    with pytest.raises(ValueError, match='needs horizon \\+ 1 = 16'):
        c.compute(np.zeros(12), make_trajectory('helix').preview(0.0, 5, 0.05))


# --------------------------------------------------------------------------------------------
# the OCP itself
# --------------------------------------------------------------------------------------------
def test_flatness_attitude_realises_the_acceleration():
    acc = np.array([[1.0, -0.5, 0.3], [0.0, 0.0, 0.0], [-2.0, 1.0, -1.0]])
    for yaw in (0.0, 0.7, -2.5):
        phi, theta, nV = flatness_attitude(acc, np.full(3, yaw), P.g)
        for i in range(3):
            c, s = np.cos, np.sin
            ez = np.array([c(phi[i]) * s(theta[i]) * c(yaw) + s(phi[i]) * s(yaw),
                           c(phi[i]) * s(theta[i]) * s(yaw) - s(phi[i]) * c(yaw),
                           c(phi[i]) * c(theta[i])])   # R(phi, theta, psi) e_z
            assert ez * nV[i] == pytest.approx(acc[i] + [0, 0, P.g], abs=1e-12)


@pytest.mark.parametrize('mode,gains', [('nmpc', 'tuned'), ('psmc', 'tuned'), ('nmpc', 'paper'), ('psmc', 'paper')])
def test_ocp_solution_satisfies_dynamics_and_bounds(mode, gains):
    g = dict(TUNED[mode]) if gains == 'tuned' else dict(PAPER[mode], solver='fatrop', compile=False)
    c = tuned(mode) if gains == 'tuned' else CLASSES[mode](P, 0.01, whole(mode, g))
    ocp = c._ensure_ocp()
    for x, ref in perturbed_problems(c, 6):
        c.reset()
        out = c.compute(x, ref)
        assert out.info['fallback'] is None, out.info['solver_status']
        X, U = c.last_plan
        assert X[0] == pytest.approx(x, abs=1e-9)                          # eq. 21b
        gaps = ocp.gaps(X, U)                                              # independent numpy model
        assert np.abs(gaps).max() < 1e-6
        # eq. 28 and the angle box, up to the interior-point solvers' bound relaxation (~tol);
        # the command itself is clipped to the box exactly
        assert np.all(U >= P.u_min - 1e-7) and np.all(U <= P.u_max + 1e-7)
        assert np.all(np.abs(X[1:, [6, 8]]) <= np.pi / 2 + 1e-7)
        assert np.all(np.abs(X[1:, 10]) <= np.pi + 1e-7)
        assert np.all(out.u >= P.u_min) and np.all(out.u <= P.u_max)
        assert out.u == pytest.approx(U[0], abs=1e-7)


def test_numpy_and_casadi_integrators_agree():
    from quad_psmc.controllers.ocp import discrete_step
    rng = np.random.default_rng(3)
    for integ in ('rk4', 'euler'):
        F = discrete_step(P, 0.05, integ)
        for _ in range(5):
            x, u = rng.normal(0, 0.5, 12), rng.uniform(P.u_min, P.u_max)
            assert np.asarray(F(x, u)).ravel() == pytest.approx(numpy_step(x, u, P, 0.05, integ), abs=1e-12)


def test_psmc_predicted_surfaces_and_reference_law():
    c = PSMC(P, 0.01, whole('psmc', dict(TUNED['psmc'], compile=False)))
    x = np.arange(12) * 0.01
    r = np.arange(12)[::-1] * 0.02
    s = surfaces(x, r, c.lam)
    for i, (p, v) in enumerate(((0, 1), (2, 3), (4, 5), (6, 7), (8, 9), (10, 11))):
        assert s[i] == pytest.approx((r[v] - x[v]) + c.lam[i] * (r[p] - x[p]))   # eq. 10, not eq. 25d
    sref = c.reference_surfaces(s)
    h = c.preview_step
    assert sref[0] == pytest.approx(s)
    assert sref[1] == pytest.approx((1 - h * c.sigma) * s - h * c.mu * s)            # eq. 24 (linear)
    cp = PSMC(P, 0.01, whole('psmc', dict(TUNED['psmc'], compile=False, reaching_law='psign')))
    sref = cp.reference_surfaces(s)
    assert sref[1] == pytest.approx((1 - h * c.sigma) * s - h * c.mu * s / (np.abs(s) + 0.05))   # eq. 15/20
    assert c.band == pytest.approx(h * c.mu / (1 - h * c.sigma))


@pytest.mark.parametrize('mode', list(CLASSES))
def test_fast_solver_agrees_with_ipopt(mode):
    """The default (FATROP, tol 1e-7) and IPOPT (tol 1e-10) reach the same optimum: |du0| < 1e-6."""
    fast = tuned(mode)
    ref_solver = CLASSES[mode](P, 0.01, whole(mode, dict(TUNED[mode], solver='ipopt', tol=1e-10, max_iter=500,
                                                         compile=False, budget_ms=0.0)))
    worst = 0.0
    for x, ref in perturbed_problems(fast, 8, seed=1):
        fast.reset()
        ref_solver.reset()
        a, b = fast.compute(x, ref), ref_solver.compute(x, ref)
        assert a.info['fallback'] is None and b.info['fallback'] is None
        worst = max(worst, float(np.abs(a.u - b.u).max()))
    assert worst < 1e-6


# --------------------------------------------------------------------------------------------
# closed loop with the tuned sets
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize('mode', list(CLASSES))
@pytest.mark.parametrize('kind,bound_cm', [('hover', 0.01), ('line', 0.2), ('helix', 0.2), ('figure8', 0.2),
                                           ('square', 0.3)])
def test_tuned_sets_track_every_trajectory(mode, kind, bound_cm):
    c = tuned(mode)
    r = run(c, kind, 8.0)
    assert r.prmse_cm() < bound_cm
    assert c.fallbacks_total == 0
    assert np.all(np.isfinite(r.u_cmd))


@pytest.mark.parametrize('mode', list(CLASSES))
def test_tuned_sets_recover_from_case1_start_and_reject_a_push(mode):
    c = tuned(mode)
    r = run(c, 'figure8', 8.0, x0=CASE1_X0)
    assert r.position_error()[-200:].max() < 0.01          # converged to the figure-8 within 6 s
    c.reset()
    r = run(c, 'hover', 8.0, disturbance=PUSH)             # 0.2 N for 2 s
    e = r.position_error()
    assert e.max() < 0.15 and e[-100:].max() < 0.01


def test_psmc_command_stays_inside_eq28_at_every_step():
    c = tuned('psmc')
    for kind, x0 in (('figure8', CASE1_X0), ('square', None)):
        c.reset()
        r = run(c, kind, 5.0, x0=x0)
        assert np.all(r.u_cmd >= P.u_min) and np.all(r.u_cmd <= P.u_max)
        # the case-1 start really pushes the inputs to the box
        if x0 is not None:
            assert np.any(np.isclose(r.u_cmd, P.u_min, atol=1e-6) | np.isclose(r.u_cmd, P.u_max, atol=1e-6))


def test_psmc_reports_the_terminal_band():
    # Table 2's PSMC: the band |s_i[N]| <= h mu_i / (1 - h sigma_i) is ~1e-2 wide and the horizon
    # 0.15 s, so from case 1's start it cannot be reached: the slack takes it up and it is reported
    c = PSMC(P, 0.01, whole('psmc', dict(PAPER['psmc'], solver='fatrop', compile=False)))
    ref = make_trajectory('hover').preview(0.0, 16, 0.01)
    out = c.compute(CASE1_X0, ref)
    assert out.info['fallback'] is None
    assert out.info['terminal_band_active'] is True and out.info['slack_max'] > 1.0
    assert out.info['band_active_total'] == 1
    c.reset()
    out = c.compute(np.zeros(12), ref)
    assert out.info['terminal_band_active'] is False and out.info['band_active_total'] == 0
    off = PSMC(P, 0.01, whole('psmc', dict(PAPER['psmc'], solver='fatrop', compile=False, terminal_band=False)))
    assert off.compute(CASE1_X0, ref).info['terminal_band_active'] is False


# --------------------------------------------------------------------------------------------
# fallback chain
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize('mode', list(CLASSES))
def test_forced_failure_falls_back_and_recovers(mode):
    c = tuned(mode)
    traj = make_trajectory('helix')
    c.force_failure()                                     # no plan yet: saturated DSMC
    out = c.compute(np.zeros(12), traj.preview(0.0, c.horizon + 1, c.preview_step))
    assert out.info['fallback'] == 'dsmc' and out.info['fallbacks_total'] == 1
    assert out.info['solver_status'] == 'forced_failure'
    x = np.zeros(12)
    x[1] = 0.02
    outs = [c.compute(x, traj.preview(0.01 * k, c.horizon + 1, c.preview_step)) for k in range(1, 3)]
    assert all(o.info['fallback'] is None for o in outs)
    plan_u = c.last_plan[1]
    c.force_failure()                                     # with a plan: its shifted command
    out = c.compute(x, traj.preview(0.03, c.horizon + 1, c.preview_step))
    assert out.info['fallback'] == 'shifted' and out.info['fallbacks_total'] == 2
    assert out.u == pytest.approx(plan_u[int(0.01 / c.preview_step + 1e-9)])   # u[1] when h == dt
    assert np.all(np.isfinite(out.u)) and np.all(out.u >= P.u_min) and np.all(out.u <= P.u_max)
    out = c.compute(x, traj.preview(0.04, c.horizon + 1, c.preview_step))
    assert out.info['fallback'] is None and out.info['solver_status'] == 'Solve_Succeeded'
    assert out.info['fallbacks_total'] == 2


def test_shifted_fallback_is_step_one_when_h_equals_dt():
    c = NMPC(P, 0.01, whole('nmpc', dict(PAPER['nmpc'], solver='fatrop', compile=False)))
    traj = make_trajectory('helix')
    c.compute(np.zeros(12), traj.preview(0.0, 16, 0.01))
    U = c.last_plan[1]
    c.force_failure(2)
    a = c.compute(np.zeros(12), traj.preview(0.01, 16, 0.01))
    b = c.compute(np.zeros(12), traj.preview(0.02, 16, 0.01))
    assert a.u == pytest.approx(U[1]) and b.u == pytest.approx(U[2])
    assert (a.info['fallback'], b.info['fallback'], b.info['fallbacks_total']) == ('shifted', 'shifted', 2)


def test_periodic_forced_failures_keep_tracking():
    c = NMPC(P, 0.01, whole('nmpc', dict(TUNED['nmpc'], force_failure_every=7, budget_ms=0.0)))
    r = run(c, 'helix', 4.0)
    assert c.fallbacks_total == 400 // 7
    assert r.prmse_cm() < 0.5 and np.all(np.isfinite(r.u_cmd))


def test_over_budget_solves_use_the_fallback():
    c = NMPC(P, 0.01, whole('nmpc', dict(TUNED['nmpc'], budget_ms=1e-6)))
    traj = make_trajectory('helix')
    outs = [c.compute(np.zeros(12), traj.preview(0.01 * k, c.horizon + 1, c.preview_step)) for k in range(3)]
    assert [o.info['fallback'] for o in outs] == ['dsmc', 'shifted', 'shifted']
    assert all(o.info['failure_reason'] == 'over_budget' for o in outs)
    assert all(np.all(np.isfinite(o.u)) for o in outs)


def test_solver_exception_and_non_finite_results_fall_back():
    c = tuned('nmpc')
    traj = make_trajectory('hover')
    ref = traj.preview(0.0, c.horizon + 1, c.preview_step)
    c.compute(np.zeros(12), ref)
    real = c.ocp.solve

    def nan_solve(*a, **k):
        out = real(*a, **k)
        out['x'] = out['x'] * np.nan
        return out

    def boom(*a, **k):
        raise RuntimeError('solver exploded')

    try:
        for fake, reason in ((nan_solve, 'non_finite'), (boom, 'exception')):
            c.ocp.solve = fake
            out = c.compute(np.zeros(12), ref)
            assert out.info['failure_reason'] == reason and out.info['fallback'] in ('shifted', 'dsmc')
            assert np.all(np.isfinite(out.u))
    finally:
        c.ocp.solve = real
    assert c.compute(np.zeros(12), ref).info['fallback'] is None


# --------------------------------------------------------------------------------------------
# compiled-solver cache
# --------------------------------------------------------------------------------------------
def test_compiled_solver_is_cached_across_processes(tmp_path):
    code = textwrap.dedent("""
        import json, sys, time
        from quad_psmc.controllers.nmpc import NMPC
        from quad_psmc.core.model import QuadParams
        from quad_psmc.io.config import gain_set
        from quad_psmc.controllers.defaults import GAIN_DEFAULTS
        t0 = time.perf_counter()
        c = NMPC(QuadParams(), 0.01, {**GAIN_DEFAULTS['nmpc'], 'horizon': 3, 'prediction_step': 0.02,
                                      'solver': 'fatrop', 'fallback_dsmc': gain_set('tuned', 'dsmc')})
        c.warmup()
        print(json.dumps({'compiled': c.ocp.compiled, 'hit': c.ocp.cache_hit, 'lib': str(c.ocp.library),
                          't': time.perf_counter() - t0}))
    """)
    env = dict(os.environ, QUAD_PSMC_CACHE_DIR=str(tmp_path / 'cache'))

    def start():
        res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True, check=True)
        import json
        return json.loads(res.stdout.strip().splitlines()[-1])

    first, second = start(), start()
    assert first['compiled'] and not first['hit']
    assert second['compiled'] and second['hit'] and second['lib'] == first['lib']
    assert first['lib'].startswith(str(tmp_path / 'cache'))
    assert len(list((tmp_path / 'cache').glob('*.so'))) == 1


def test_without_a_compiler_it_warns_and_runs_uncompiled(tmp_path, monkeypatch):
    monkeypatch.setenv('QUAD_PSMC_CACHE_DIR', str(tmp_path))
    monkeypatch.setenv('CC', str(tmp_path / 'no-such-compiler'))
    with pytest.warns(RuntimeWarning, match='running uncompiled'):
        c = NMPC(P, 0.01, whole('nmpc', {'horizon': 3, 'prediction_step': 0.02,
                                         'fallback_dsmc': gain_set('tuned', 'dsmc')}))
        c.warmup()
    assert not c.ocp.compiled
    out = c.compute(np.zeros(12), make_trajectory('hover').preview(0.0, 4, 0.02))
    assert out.info['fallback'] is None
    assert out.u == pytest.approx([P.m * P.g, 0, 0, 0], abs=1e-6)


# --------------------------------------------------------------------------------------------
# the paper sets (documented failure of the x-y loop)
# --------------------------------------------------------------------------------------------
def test_paper_nmpc_has_no_effective_xy_feedback():
    """Table 2's NMPC (N = 15, h = 10 ms): follows a trajectory it starts on only through the
    flatness feed-forward; without it (level attitude reference) the helix is not tracked at all,
    and from case 1's offset start x-y run away while z is held."""
    g = dict(PAPER['nmpc'], solver='fatrop', compile=False)   # same optimum as ipopt_paper, faster
    c = NMPC(P, 0.01, whole('nmpc', g))
    r = run(c, 'helix', 6.0)
    assert r.prmse_cm() < 3.0                                  # feed-forward only
    c = NMPC(P, 0.01, whole('nmpc', dict(g, attitude_ref='level')))
    r = run(c, 'helix', 12.0)
    e = r.ref_pos - r.x[:, [0, 2, 4]]
    assert r.prmse_cm() > 40.0 and np.sqrt(np.mean(e[:, 2] ** 2)) < 0.01   # x-y lost, z tracked
    c = NMPC(P, 0.01, whole('nmpc', g))
    r = run(c, 'figure8', 6.0, x0=CASE1_X0)
    e = r.ref_pos - r.x[:, [0, 2, 4]]
    assert r.prmse_cm() > 100.0 and np.abs(e[-100:, 2]).max() < 0.1


def test_paper_nmpc_ipopt_paper_matches_fatrop_on_the_failure():
    """The x-y failure is the formulation's, not the solver's: the paper's IPOPT settings give the
    commands of the paper set's FATROP."""
    a = NMPC(P, 0.01, whole('nmpc', dict(PAPER['nmpc'], solver='ipopt_paper', compile=False)))
    b = NMPC(P, 0.01, whole('nmpc', dict(PAPER['nmpc'], solver='fatrop', compile=False)))
    ra, rb = run(a, 'figure8', 0.5, x0=CASE1_X0), run(b, 'figure8', 0.5, x0=CASE1_X0)
    assert np.abs(ra.u_cmd - rb.u_cmd).max() < 1e-4
    assert a.fallbacks_total == 0


def test_paper_psmc_does_not_correct_xy_errors():
    c = PSMC(P, 0.01, whole('psmc', dict(PAPER['psmc'], solver='fatrop', compile=False)))
    r = run(c, 'hover', 8.0, disturbance=PUSH)
    e = r.ref_pos - r.x[:, [0, 2, 4]]
    assert np.linalg.norm(e[-1, :2]) > 0.08                   # the push is never taken back (lambda_x = 0.05)
    assert np.abs(e[:, 2]).max() < 0.01


def test_preview_dataclass_contract():
    c = tuned('psmc')
    ref = make_trajectory('line').preview(1.0, c.horizon + 1, c.preview_step)
    assert isinstance(ref, Preview) and len(ref) == c.horizon + 1
    out = c.compute(np.zeros(12), ref)
    for key in ('solver_status', 'solve_time_s', 'iterations', 'fallback', 'fallbacks_total', 'terminal_band_active'):
        assert key in out.info
    assert isinstance(out.info['solver_status'], str) and isinstance(out.info['fallbacks_total'], int)
    assert out.attitude_ref.shape == (3,) and out.u.shape == (4,)

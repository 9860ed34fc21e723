"""Real-time iteration MPC (solver 'rti'): the QP layout, fixed point and convergence of the SQP
iterations, the QP solvers, closed loop within 5 % (or 0.05 cm) of the converged solver on case 1's
start and case 2's gusts, the fallback chain when a QP fails, and gains passed in (no YAML read).

Closed loops run in-process (simulation.run_scenario_in_process), durations kept short.
"""
import casadi as ca
import numpy as np
import pytest

from quad_psmc.io.config import gain_set
from quad_psmc.controllers.nmpc import NMPC
from quad_psmc.controllers.ocp import ShootingOCP, rti, shift_map
from quad_psmc.controllers.psmc import PSMC
from quad_psmc.core.model import QuadParams
from quad_psmc.io.scenario import load_scenario
from quad_psmc.core.simulation import run_scenario_in_process
from quad_psmc.core.trajectories import make_trajectory
from conftest import whole

P = QuadParams()
CLASSES = {'nmpc': NMPC, 'psmc': PSMC}
DSMC_GAINS = gain_set('hand', 'dsmc')
_CTRL = {}


def ctrl(mode, solver):
    """One warmed-up controller of the reference (hand) set per (mode, solver), reset before each use; the caller passes
    the fallback DSMC's gains as the node does."""
    if (mode, solver) not in _CTRL:
        c = CLASSES[mode](P, 0.01, whole(mode, dict(gain_set('hand', mode), solver=solver, budget_ms=0.0,
                                        fallback_dsmc=DSMC_GAINS)))
        c.warmup()
        _CTRL[mode, solver] = c
    c = _CTRL[mode, solver]
    c.reset()
    return c


def problem(c, t=4.0, seed=0):
    """(x, preview) near the figure-8 at time t, state perturbed."""
    rng = np.random.default_rng(seed)
    ref = make_trajectory('figure8').preview(t, c.horizon + 1, c.preview_step)
    x = np.zeros(12)
    x[[0, 2, 4]], x[[1, 3, 5]] = ref.pos[0], ref.vel[0]
    return x + rng.normal(0, 0.03, 12), ref


# --------------------------------------------------------------------------------------------
# the QP layout and the SQP iterations
# --------------------------------------------------------------------------------------------
def test_qp_layout_is_the_same_problem_as_the_nlp_layout():
    """'qp' puts the slacks with the last input and the band rows on F(x_{N-1}, u_{N-1}): at a point
    where the dynamics hold, cost and terminal rows equal the 'nlp' layout's."""
    c = PSMC(P, 0.01, whole('psmc', dict(gain_set('hand', 'psmc'), compile=False, fallback_dsmc=DSMC_GAINS)))
    a = ShootingOCP('a', P, c.N, c.h, c.integrator, c._costs(), layout='nlp')
    b = ShootingOCP('b', P, c.N, c.h, c.integrator, c._costs(), layout='qp')
    rng = np.random.default_rng(1)
    X, U, E = np.zeros((c.N + 1, 12)), rng.uniform(P.u_min, P.u_max, (c.N, 4)) * 0.1, rng.uniform(0, 1, 6)
    X[0] = rng.normal(0, 0.1, 12)
    for k in range(c.N):
        X[k + 1] = np.asarray(a.F(X[k], U[k])).ravel()
    p = rng.normal(0, 1, a.np_)
    fa = ca.Function('fa', [a.w, a.P], [a.J, a.g])(a.pack(X, U, E), p)
    fb = ca.Function('fb', [b.w, b.P], [b.J, b.g])(b.pack(X, U, E), p)
    assert float(fa[0]) == pytest.approx(float(fb[0]), rel=1e-12)
    assert np.asarray(fa[1])[-12:] == pytest.approx(np.asarray(fb[1])[-12:], abs=1e-12)   # band rows
    assert b.unpack(b.pack(X, U, E))[2] == pytest.approx(E)
    assert list(b.ei) == list(range(c.N * 16, c.N * 16 + 6))                        # e after u_{N-1}


@pytest.mark.parametrize('mode', list(CLASSES))
def test_rti_step_from_the_optimum_stays_there(mode):
    c, conv = ctrl(mode, 'rti'), ctrl(mode, 'fatrop')
    x, ref = problem(c)
    conv.compute(x, ref)
    X, U = conv.last_plan
    E = conv.ocp.unpack(conv._warm[0])[2]
    w = c._ensure_ocp().ocp.pack(X, U, E)
    c.compute(x, ref)                              # fills the parameter vector
    sol = c.ocp.solve(c._P, w)                     # one iteration (warm)
    assert sol['ok'] and sol['iterations'] == 1
    assert np.abs(sol['x'] - w).max() < 1e-6


@pytest.mark.parametrize('mode', list(CLASSES))
def test_cold_rti_converges_to_the_converged_solvers_optimum(mode):
    c, conv = ctrl(mode, 'rti'), ctrl(mode, 'fatrop')
    for seed in range(3):
        c.reset()
        conv.reset()
        x, ref = problem(c, t=2.0 + 3 * seed, seed=seed)
        a, b = c.compute(x, ref), conv.compute(x, ref)
        assert a.info['fallback'] is None and a.info['iterations'] > 1    # iterated to convergence
        assert np.abs(a.u - b.u).max() < 1e-6


def test_extra_iterations_when_time_allows():
    one = ctrl('nmpc', 'rti')
    more = NMPC(P, 0.01, whole('nmpc', dict(gain_set('hand', 'nmpc'), budget_ms=0.0, rti_time_ms=1000.0,
                                            fallback_dsmc=DSMC_GAINS)))
    traj = make_trajectory('helix')
    x = np.zeros(12)
    for c in (one, more):
        c.compute(x, traj.preview(0.0, c.horizon + 1, c.preview_step))
    x[1] = 0.3                                     # a kick: the warm start is now far off
    a = one.compute(x, traj.preview(0.01, one.horizon + 1, one.preview_step))
    b = more.compute(x, traj.preview(0.01, more.horizon + 1, more.preview_step))
    assert a.info['iterations'] == 1 and b.info['iterations'] > 1


@pytest.mark.parametrize('qp', ['osqp', 'qrqp'])
def test_other_qp_solvers_take_the_same_step(qp):
    ref_c = ctrl('nmpc', 'rti')
    c = NMPC(P, 0.01, whole('nmpc', dict(gain_set('hand', 'nmpc'), rti_qp=qp, compile=False, fallback_dsmc=DSMC_GAINS)))
    x, ref = problem(ref_c)
    assert np.abs(c.compute(x, ref).u - ref_c.compute(x, ref).u).max() < 1e-5


def test_rti_gain_errors():
    with pytest.raises(ValueError, match=r"gain 'rti_qp' must be one of \['hpipm', 'osqp', 'qrqp'\]"):
        NMPC(P, 0.01, whole('nmpc', {'rti_qp': 'gurobi'}))
    with pytest.raises(ValueError, match=r"gain 'rti_iterations' must be >= 1"):
        PSMC(P, 0.01, whole('psmc', {'rti_iterations': 0}))
    with pytest.raises(ValueError, match=r"gain 'fallback_dsmc' must be a mapping"):
        NMPC(P, 0.01, whole('nmpc', {'fallback_dsmc': 3}))
    with pytest.raises(ValueError, match=r"or 'rti' \(real-time iteration\)"):
        NMPC(P, 0.01, whole('nmpc', {'solver': 'sqp'}))


def test_shift_map_moves_the_plan_by_the_elapsed_time():
    c = ctrl('nmpc', 'rti')
    ocp = c._ensure_ocp().ocp
    X = np.arange((c.N + 1) * 12, dtype=float).reshape(c.N + 1, 12)
    U = np.arange(c.N * 4, dtype=float).reshape(c.N, 4)
    ia, ib, a = shift_map(ocp, 0.2)                # one 10 ms step of a 50 ms plan
    Xs, Us, _ = ocp.unpack(ocp.pack(X, U)[ia] * (1 - a) + ocp.pack(X, U)[ib] * a)
    assert Xs[:-1] == pytest.approx(0.8 * X[:-1] + 0.2 * X[1:])
    assert Xs[-1] == pytest.approx(X[-1]) and Us == pytest.approx(U)


# --------------------------------------------------------------------------------------------
# closed loop against the converged solver (the accuracy bound), two of the paper's cases
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize('mode', list(CLASSES))
@pytest.mark.parametrize('case,duration', [('case1_figure8', 8.0), ('case2_square_wind', 15.0)])
def test_rti_closed_loop_within_5_percent_of_the_converged_solver(mode, case, duration):
    scenario = load_scenario(case)
    runs = {}
    for solver in ('fatrop', 'rti'):
        c = ctrl(mode, solver)
        runs[solver] = run_scenario_in_process(scenario, c, P, duration=duration)
        assert c.fallbacks_total == 0
    conv, rti = runs['fatrop'].prmse_cm(), runs['rti'].prmse_cm()
    assert abs(rti - conv) <= max(0.05 * conv, 0.05), (conv, rti)
    assert np.all(runs['rti'].u_cmd >= P.u_min) and np.all(runs['rti'].u_cmd <= P.u_max)


# --------------------------------------------------------------------------------------------
# fallback chain and gains passed in
# --------------------------------------------------------------------------------------------
def test_failed_qp_falls_back_shifted_then_dsmc_and_recovers():
    c = ctrl('psmc', 'rti')
    traj = make_trajectory('helix')
    x = np.zeros(12)
    for k in range(2):
        assert c.compute(x, traj.preview(0.01 * k, c.horizon + 1, c.preview_step)).info['fallback'] is None
    real = c.ocp.iterate

    def failing(P_, w):
        w_, d, _, n, f = real(P_, w)
        return w_, d, False, n, f
    c.ocp.iterate = failing
    try:
        kinds = [c.compute(x, traj.preview(0.01 * k, c.horizon + 1, c.preview_step)).info
                 for k in range(2, 2 + 5 * c.N)]
    finally:
        del c.ocp.iterate
    assert kinds[0]['fallback'] == 'shifted' and kinds[0]['solver_status'] == 'hpipm_failed'
    assert kinds[-1]['fallback'] == 'dsmc'                     # the plan (N h = 0.75 s) ran out
    assert kinds[-1]['fallbacks_total'] == 5 * c.N
    out = c.compute(x, traj.preview(0.01 * (2 + 5 * c.N), c.horizon + 1, c.preview_step))
    assert out.info['fallback'] is None and out.info['solver_status'] == 'Solve_Succeeded'


def test_a_qp_the_fast_mode_fails_is_retried_in_hpipms_robust_mode():
    c = ctrl('nmpc', 'rti')
    s = c._ensure_ocp()
    fast = s.qp
    opts = rti.qp_options('hpipm', s.ocp)
    opts['hpipm']['iter_max'] = 1                    # fails every QP
    s.qp = ca.conic('failing', 'hpipm', {'h': s.qpdata.sparsity_out(0), 'a': s.qpdata.sparsity_out(2)}, opts)
    before = s.qp_retries
    try:
        x, ref = problem(c)
        out = c.compute(x, ref)
    finally:
        s.qp = fast
    assert out.info['fallback'] is None and out.info['solver_status'] == 'Solve_Succeeded'
    assert s.qp_retries - before == out.info['iterations'] >= 1
    assert np.abs(out.u - ctrl('nmpc', 'fatrop').compute(x, ref).u).max() < 1e-6


def test_fallback_dsmc_uses_the_gains_passed_in():
    g = dict(DSMC_GAINS, sigma=[1.5, 1.5, 5.0, 30.0, 30.0, 10.0])
    c = NMPC(P, 0.01, whole('nmpc', dict(gain_set('hand', 'nmpc'), fallback_dsmc=g)))
    assert c.fallback.dsmc.sigma.tolist() == g['sigma'] and c.fallback.dsmc.saturate

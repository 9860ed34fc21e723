"""The real-time iteration as one compiled call (controllers/ocp/hpipm.py) against the path before it
(HPIPM through CasADi's QP interface, ``rti_qp: hpipm_casadi``), its unconstrained first try against
the interior point alone, and reuse in one process (controllers/pool.py, the shared solvers).

"Same solution" is stated per step, on the same inputs: one path flies the scenario, the other is
handed the states and previews that path's controller saw, step by step (its own warm start carried
along), with the same solver status and fallback at every step. Both stop HPIPM's interior point
at a mean complementarity of 1e-10; where inequalities are active that leaves up to ~4e-5 in a
command (PSMC's band on case 1's start; today's path is up to 7e-6 from HPIPM run to 1e-14 there),
where none is, the paths agree to rounding. So: every step within ``U_TOL`` = 1e-4, the median
step within ``U_MEDIAN`` = 1e-7. (Flown each on its own, the closed loops drift apart from those
differences: case 1's 35 deg start amplifies 1e-8 to ~1e-5 within 0.5 s.)
"""
import numpy as np
import pytest

from quad_psmc.controllers import make_controller
from quad_psmc.controllers.ocp import hpipm
from quad_psmc.controllers.ocp.controller import clear_solver_cache
from quad_psmc.controllers.pool import ControllerPool, frozen, pooled_controller, pooled_rescue
from quad_psmc.core import preview_cache
from quad_psmc.core.model import QuadParams
from quad_psmc.core.preview_cache import CachedTrajectory
from quad_psmc.core.trajectories import make_trajectory
from quad_psmc.core.simulation import run_scenario_in_process
from quad_psmc.io.config import gain_set
from quad_psmc.io.scenario import load_scenario

P = QuadParams()
RESCUE = dict(gain_set('tuned', 'dsmc'), saturate=True)
U_TOL = 1e-4
U_MEDIAN = 1e-7
pytestmark = pytest.mark.skipif(not hpipm.available(), reason='this CasADi ships no HPIPM to build on')


class Recording:
    """A controller whose every step's info is kept."""

    def __init__(self, ctrl):
        self.ctrl, self.infos, self.inputs, self.u = ctrl, [], [], []
        self.horizon, self.preview_step = ctrl.horizon, getattr(ctrl, 'preview_step', ctrl.dt)
        self.needs_domain = ctrl.needs_domain

    def compute(self, x, ref):
        out = self.ctrl.compute(x, ref)
        self.infos.append(out.info)
        self.inputs.append((np.array(x), ref))
        self.u.append(out.u)
        return out


def mpc(mode, qp='hpipm', **over):
    c = make_controller(mode, P, 0.01, dict(gain_set('tuned', mode), budget_ms=0.0, rti_qp=qp, **over))
    c.warmup()
    return c


def fly(ctrl, scenario, duration):
    """(the loop's result, the controller's Recording)."""
    rec = Recording(ctrl)
    sim = run_scenario_in_process(load_scenario(scenario), rec, P, duration=duration,
                                  rescue=make_controller('dsmc', P, 0.01, RESCUE))
    return sim, rec


def replay(ctrl, rec):
    """``ctrl`` handed the inputs ``rec``'s controller saw, in order: its Recording."""
    ctrl.reset()
    out = Recording(ctrl)
    for x, ref in rec.inputs:
        out.compute(x, ref)
    return out


def qp_counts(ctrl):
    """Wrap the solver: count the QPs and those the unconstrained try solved."""
    counts = {'qps': 0, 'unconstrained': 0}
    real = ctrl.ocp.solve

    def solve(*a, **k):
        sol = real(*a, **k)
        counts['qps'] += sol['iterations']
        counts['unconstrained'] += sol.get('qp_unconstrained', 0)
        return sol
    ctrl.ocp.solve = solve
    return counts


def same_steps(a, b):
    """Asserts the same statuses and fallbacks at every step of two Recordings of the same inputs,
    every command within U_TOL and the median step within U_MEDIAN; returns the largest difference."""
    assert len(a.infos) == len(b.infos) > 0
    assert [i['solver_status'] for i in a.infos] == [i['solver_status'] for i in b.infos]
    assert [i['fallback'] for i in a.infos] == [i['fallback'] for i in b.infos]
    du = np.abs(np.array(a.u) - np.array(b.u)).max(axis=1)
    assert du.max() <= U_TOL and np.median(du) <= U_MEDIAN, (du.max(), np.median(du))
    return float(du.max())


@pytest.mark.parametrize('mode', ['nmpc', 'psmc'])
@pytest.mark.parametrize('scenario,duration', [('case1_figure8', 3.0), ('case2_square_wind', 4.0)])
def test_native_rti_matches_the_casadi_path_step_by_step(mode, scenario, duration):
    new, old = mpc(mode), mpc(mode, 'hpipm_casadi')
    assert new.ocp.native is not None and old.ocp.native is None
    counts = qp_counts(new)
    _, b = fly(old, scenario, duration)
    same_steps(replay(new, b), b)
    if scenario == 'case1_figure8':      # the 35 deg start saturates: the interior point solved some QPs
        assert 0 < counts['unconstrained'] < counts['qps'], counts
    else:
        assert counts['unconstrained'] > 0, counts


@pytest.mark.parametrize('mode', ['nmpc', 'psmc'])
def test_the_unconstrained_first_try_gives_the_interior_points_solution(mode):
    """The try is kept only where it satisfies every bound and row and the slacks' multipliers are
    >= 0 (then it is the QP's optimum); switched off, every QP goes to the interior point."""
    a_ctrl, b_ctrl = mpc(mode), mpc(mode)
    b_ctrl.ocp.native.unconstrained = False
    ca_, cb = qp_counts(a_ctrl), qp_counts(b_ctrl)
    _, a = fly(a_ctrl, 'case1_figure8', 3.0)
    assert same_steps(a, replay(b_ctrl, a)) <= 1e-5     # measured: 1e-10 (NMPC), 1e-6 (PSMC)
    assert cb['unconstrained'] == 0 and 0 < ca_['unconstrained'] < ca_['qps'], (ca_, cb)


def test_a_qp_the_fast_mode_fails_is_retried_in_robust_mode():
    c = mpc('nmpc')
    ref = mpc('nmpc', 'hpipm_casadi')
    n = c.ocp.native
    n.unconstrained = False
    n.configure(0, 'speed_abs', 1, 1e-10)          # one interior-point iteration: every QP fails
    _, b = fly(ref, 'case2_square_wind', 1.0)
    a = replay(c, b)
    assert c.ocp.qp_retries == sum(i['iterations'] for i in a.infos) > 100
    same_steps(a, b)


def test_failed_qps_fall_back_shifted_then_dsmc_and_recover():
    c = mpc('psmc')
    n = c.ocp.native
    scenario = load_scenario('helix')
    traj = make_trajectory(**scenario['trajectory'])
    x = np.zeros(12)
    prev = [traj.preview(0.01 * k, c.horizon + 1, c.preview_step) for k in range(3 + 5 * c.N)]
    assert c.compute(x, prev[0]).info['fallback'] is None
    n.unconstrained = False
    n.configure(0, 'speed_abs', 1, 1e-10)
    n.configure(1, 'robust', 0, None)              # no retry: every QP fails
    infos = [c.compute(x, prev[k]).info for k in range(1, 1 + 5 * c.N)]
    assert infos[0]['fallback'] == 'shifted' and infos[0]['solver_status'] == 'hpipm_failed'
    assert infos[-1]['fallback'] == 'dsmc' and infos[-1]['fallbacks_total'] == 5 * c.N
    n.configure(0, *hpipm.FAST)
    n.unconstrained = True
    out = c.compute(x, prev[1 + 5 * c.N])
    assert out.info['fallback'] is None and out.info['solver_status'] == 'Solve_Succeeded'


@pytest.mark.parametrize('mode', ['dsmc', 'smc', 'ibc', 'nmpc', 'psmc'])
def test_a_reused_controller_flies_bit_identically_to_a_fresh_one(mode):
    """A pooled controller that flew another run first (gusts, another seed) flies the next run as
    a new one would: the same bits in every command and state."""
    gains = dict(gain_set('tuned', mode), **({'budget_ms': 0.0} if mode in ('nmpc', 'psmc') else {}))
    pool = ControllerPool()
    first = pool.get(mode, P, 0.01, gains)
    fly(first, 'case2_square_wind', 2.0)
    again = pool.get(mode, P, 0.01, gains)
    assert again is first and pool.built == 1 and pool.reused == 1
    a = fly(again, 'case3_helix_mismatch', 2.0)[0]
    clear_solver_cache()
    b = fly(make_controller(mode, P, 0.01, dict(gains)), 'case3_helix_mismatch', 2.0)[0]
    assert np.array_equal(a.u_cmd, b.u_cmd) and np.array_equal(a.x, b.x)


@pytest.mark.parametrize('mode', ['nmpc', 'psmc'])
def test_another_gain_set_of_the_same_problem_shares_the_compiled_solver(mode):
    """Its solver is a copy of the one built before (no new problem, no compile), with its own
    state: the run equals one with a solver built afresh, and differs from the first gains'."""
    base = gain_set('tuned', mode)
    other = dict(base, R=[2.0, 1e-2, 1e-2, 1e-3], budget_ms=0.0)
    first = mpc(mode)
    shared = make_controller(mode, P, 0.01, other)
    shared._ensure_ocp()
    assert shared.ocp is not first.ocp and shared.ocp.library == first.ocp.library
    assert shared.ocp.build_time_s < 0.05 * first.ocp.build_time_s
    assert shared.ocp.native._h != first.ocp.native._h              # its own HPIPM workspace
    a = fly(shared, 'case2_square_wind', 2.0)[0]
    f = fly(first, 'case2_square_wind', 2.0)[0]
    clear_solver_cache()
    b = fly(make_controller(mode, P, 0.01, other), 'case2_square_wind', 2.0)[0]
    assert np.array_equal(a.u_cmd, b.u_cmd)
    assert np.abs(a.u_cmd - f.u_cmd).max() > 1e-4


def test_the_pool_keys_on_every_gain_and_forgets_the_oldest():
    pool = ControllerPool(size=2)
    g = gain_set('tuned', 'dsmc')
    a = pool.get('dsmc', P, 0.01, g)
    assert pool.get('dsmc', P, 0.01, dict(g)) is a                      # an equal dict: the same one
    b = pool.get('dsmc', P, 0.01, dict(g, eta=g['eta'] * 2))            # one gain changed: another
    c = pool.get('dsmc', P, 0.02, g)                                    # another period: another
    assert len({id(a), id(b), id(c)}) == 3 and len(pool) == 2 and pool.built == 3
    assert pool.get('dsmc', P, 0.01, g) is not a                        # a was the oldest: rebuilt
    assert frozen({'R': np.array([1, 2.0]), 'k': 3}) == frozen({'k': 3.0, 'R': [1.0, 2.0]})
    r = pooled_rescue(P, 0.01, g)                                       # the rescue law: saturated
    assert r.saturate and pooled_rescue(P, 0.01, dict(g)) is r and r is not pooled_controller('dsmc', P, 0.01, g)
    with pytest.raises(TypeError, match='cannot key a controller on object'):
        frozen({'x': object()})


def test_cached_previews_fly_the_run_bit_for_bit():
    """A run on the cached previews equals one on the trajectory itself; the next run with the same
    trajectory, period and rows reads the same table; any other time goes to the trajectory."""
    s = load_scenario('case2_square_wind')
    preview_cache.clear()
    dsmc = make_controller('dsmc', P, 0.01, gain_set('tuned', 'dsmc'))
    runs = []
    for cached in (True, True, False):
        dsmc.reset()
        traj = CachedTrajectory(s['trajectory'], s['dt'], 200) if cached else None
        runs.append(run_scenario_in_process(s, dsmc, P, duration=2.0, trajectory=traj))
    assert preview_cache.tables() == 1
    for r in runs[:2]:
        assert np.array_equal(r.u_cmd, runs[2].u_cmd) and np.array_equal(r.x, runs[2].x)
    t = CachedTrajectory(s['trajectory'], s['dt'], 200)
    plain = make_trajectory(**s['trajectory'])
    assert np.array_equal(t.preview(0.005, 4, 0.01).pos, plain.preview(0.005, 4, 0.01).pos)   # off the grid
    assert np.array_equal(t.preview(3.0, 1, 0.01).pos, plain.preview(3.0, 1, 0.01).pos)       # past the run
    assert preview_cache.tables() == 1
    with pytest.raises(ValueError, match='read-only'):
        t.preview(0.5, 1, s['dt']).pos[0, 0] = 1.0

"""DSMC (docs/model.md §4) in-process: the law itself, the tuned set on every trajectory, the paper set."""
import math

import numpy as np
import pytest

from quad_psmc.io.config import gain_set
from quad_psmc.controllers.dsmc import DSMC, psign
from quad_psmc.core.model import QuadParams
from quad_psmc.core.simulation import run_closed_loop
from quad_psmc.core.trajectories import make_trajectory

P = QuadParams()
TUNED = gain_set('tuned', 'dsmc')
PAPER = gain_set('paper', 'dsmc')
CASE1_X0 = np.zeros(12)
CASE1_X0[[0, 2, 4]] = [1.0, -0.5, 0.5]
CASE1_X0[[6, 8, 10]] = np.radians([-15.0, 35.0, 40.0])


def test_paper_gain_set_is_table2_verbatim():
    assert PAPER['lambda'] == [71, 71, 18.5, 10, 10, 25]
    assert PAPER['mu'] == [7.9, 7.9, 0.9, 1.9, 1.9, 6.9]
    assert PAPER['sigma'] == [0.02, 0.02, 0.18, 0.2, 0.2, 0.5]
    assert PAPER['eta'] == 0.05


def test_virtual_command_equals_the_closed_form():
    # docs/model.md §4: a = r_a + lambda e_v + sigma s + mu psign(s) for a reference with constant acceleration
    c = DSMC(P, 0.01, TUNED)
    ref = make_trajectory('line', speed=0.0).preview(0.0, 2, 0.01)
    ref.acc[:] = [0.3, 0.0, 0.0]
    ref.vel[1] = ref.vel[0] + 0.01 * ref.acc[0]
    ref.pos[1] = ref.pos[0] + 0.01 * ref.vel[0] + 0.5e-4 * ref.acc[0]
    x = np.zeros(12)
    x[0], x[1] = -0.1, 0.05  # e_p = 0.1, e_v = -0.05
    a_pred, s = c._channel(0, ref.pos[0, 0], ref.vel[0, 0], ref.pos[1, 0], ref.vel[1, 0], x[0], x[1])
    lam, sig, mu = c.lam[0], c.sigma[0], c.mu[0]
    s_hand = -0.05 + lam * 0.1
    assert s == pytest.approx(s_hand)
    # the one-step prediction drops the 1/2 h^2 r_a term: exact up to that
    a_hand = 0.3 + lam * -0.05 + sig * s_hand + mu * psign(s_hand, 0.05)
    assert a_pred == pytest.approx(a_hand, abs=lam * 0.5 * 0.01 * 0.3 + 1e-9)


def test_hover_command_is_weight():
    c = DSMC(P, 0.01, TUNED)
    out = c.compute(np.zeros(12), make_trajectory('hover').preview(0.0, 2, 0.01))
    assert out.u == pytest.approx([P.m * P.g, 0, 0, 0], abs=1e-9)
    assert out.attitude_ref == pytest.approx([0, 0, 0], abs=1e-12)


@pytest.mark.parametrize('kind,bound_cm', [('hover', 0.01), ('line', 0.5), ('helix', 0.5), ('figure8', 0.5),
                                           ('square', 1.0)])
def test_tuned_dsmc_tracks_every_trajectory(kind, bound_cm):
    r = run_closed_loop(DSMC(P, 0.01, TUNED), make_trajectory(kind), 20.0)
    assert r.prmse_cm() < bound_cm
    assert r.position_error().max() < 0.02


def test_tuned_dsmc_recovers_case1_off_equilibrium_start():
    r = run_closed_loop(DSMC(P, 0.01, TUNED), make_trajectory('figure8'), 20.0, x0=CASE1_X0)
    e = r.position_error()
    assert e[0] == pytest.approx(math.sqrt(1 + 0.25 + 0.25), abs=1e-9)
    assert e[500:].max() < 0.01          # converged within 5 s
    assert e[-500:].max() < 1e-3


def test_saturate_option_clips_to_eq28():
    r = run_closed_loop(DSMC(P, 0.01, dict(TUNED, saturate=True)), make_trajectory('figure8'), 10.0, x0=CASE1_X0)
    assert np.all(r.u_cmd <= P.u_max + 1e-12) and np.all(r.u_cmd >= P.u_min - 1e-12)
    assert r.position_error()[-100:].max() < 0.01


def test_paper_gains_diverge_in_this_discrete_loop():
    # Documented finding (README): Table 2's position gains (lambda = 71, mu/eta = 158) give
    # h (lambda + sigma + mu/eta) = 2.3 > 2 in the x, y channels: the discrete loop is unstable,
    # even in hover, where rounding noise alone grows.
    r = run_closed_loop(DSMC(P, 0.01, PAPER), make_trajectory('hover'), 10.0)
    assert r.position_error()[-1] > 1.0
    h = 0.01
    lam, mu, sig, eta = (np.asarray(PAPER[k], float) for k in ('lambda', 'mu', 'sigma', 'eta'))
    assert (h * (lam + sig + mu / eta))[:2] == pytest.approx([2.29, 2.29], abs=0.01)


@pytest.mark.parametrize('gains,msg', [({'lambda': [1, 2, 3]}, "'lambda' needs 6 values"),
                                       ({'mu': [1, 1, 1, 1, 1, -1]}, "'mu' must be >= 0"),
                                       ({'sigma': [1, 1, 1, 1, 1, float('nan')]}, "'sigma' must be finite"),
                                       ({'sigma': [200, 1, 1, 1, 1, 1]}, 'h sigma < 1'),
                                       ({'gain': 1}, 'unknown dsmc gain'),
                                       ({'eta': 0}, "'eta' must be > 0")])
def test_bad_gains_are_rejected_with_the_key(gains, msg):
    with pytest.raises(ValueError, match=msg):
        DSMC(P, 0.01, dict(TUNED, **gains))

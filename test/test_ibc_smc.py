"""SMC and IBC (Table 3's baselines) in-process: equilibrium, every trajectory, the shipped
scenarios, the integral action of IBC against constant disturbances, gain validation."""
import numpy as np
import pytest
from conftest import reference_gains

from quad_psmc.io.config import gain_set
from quad_psmc.controllers import make_controller
from quad_psmc.controllers.dsmc import DSMC
from quad_psmc.controllers.ibc import IBC
from quad_psmc.controllers.smc import SMC
from quad_psmc.core.model import QuadParams
from quad_psmc.io.scenario import load_scenario
from quad_psmc.core.simulation import run_closed_loop, run_scenario_in_process
from quad_psmc.core.trajectories import make_trajectory

P = QuadParams()
CLASSES = {'smc': SMC, 'ibc': IBC}


@pytest.mark.parametrize('mode', ['smc', 'ibc'])
def test_registry_and_paper_set_equal_hand(mode):
    c = make_controller(mode, P, 0.01, reference_gains(mode))
    assert isinstance(c, CLASSES[mode])
    # the paper gives no gains: its set holds the hand-tuned ones (tuned is the tuner's)
    assert gain_set('paper', mode) == gain_set('hand', mode) != gain_set('tuned', mode)


@pytest.mark.parametrize('mode', ['smc', 'ibc'])
def test_hover_command_is_weight(mode):
    c = CLASSES[mode](P, 0.01, reference_gains(mode))
    ref = make_trajectory('hover').preview(0.0, 2, 0.01)
    for _ in range(3):
        out = c.compute(np.zeros(12), ref)
        assert out.u.tolist() == pytest.approx([P.m * P.g, 0, 0, 0], abs=1e-12)
        assert out.attitude_ref.tolist() == pytest.approx([0, 0, 0], abs=1e-12)


# measured PRMSE (cm), 15 s: smc 0 / 0.0028 / 0.0016 / 0.0024 / 0.0057, ibc 0 / 0.010 / 0.0053 / 0.0078 / 0.017
@pytest.mark.parametrize('mode', ['smc', 'ibc'])
@pytest.mark.parametrize('kind', ['hover', 'line', 'helix', 'figure8', 'square'])
def test_tracks_every_trajectory(mode, kind):
    r = run_closed_loop(CLASSES[mode](P, 0.01, reference_gains(mode)), make_trajectory(kind), 15.0)
    assert r.prmse_cm() < (0.001 if kind == 'hover' else 0.05)
    assert r.position_error().max() < 0.005


# measured (cm): smc 19.2 / 1.77 / 20.9 / 0.002 / 5.09, ibc 12.4 / 2.32 / 5.59 / 0.009 / 2.79 (docs/ibc_smc.md)
# (SMC, IBC) PRMSE bounds in cm. The wind scenarios' bounds follow the shipped wind coupling
# K_f = 0.2 N s/m (measured: case 2 SMC 7.9, IBC 4.4; line + wind SMC 23.1, IBC 5.7; with 0.1 they
# were 1.8, 2.3, 5.1, 2.8).
BOUNDS = {'case1_figure8': (25.0, 25.0), 'case2_square_wind': (11.0, 6.5), 'case3_helix_mismatch': (30.0, 10.0),
          'table3_line': (0.05, 0.05), 'table3_line_wind': (32.0, 8.0)}


@pytest.mark.parametrize('mode', ['smc', 'ibc'])
@pytest.mark.parametrize('name', list(BOUNDS))
def test_shipped_scenarios(mode, name):
    r = run_scenario_in_process(load_scenario(name), CLASSES[mode](P, 0.01, reference_gains(mode)))
    assert np.all(np.isfinite(r.x))
    assert r.prmse_cm() < BOUNDS[name][mode == 'ibc']
    assert r.position_error()[-50:].max() < 0.01       # back on the path at the end


def _hover(ctrl, dist):
    return run_closed_loop(ctrl, make_trajectory('hover'), 15.0, disturbance=lambda k, t: dist)


def test_ibc_integral_removes_constant_force_offset():
    dist = {'force': (0.2, 0.0, 0.0)}
    r_ibc = _hover(IBC(P, 0.01, reference_gains('ibc')), dist)
    r_dsmc = _hover(DSMC(P, 0.01, reference_gains('dsmc')), dist)
    assert r_ibc.position_error()[-1] < 1e-3            # measured 2e-11 m
    assert r_ibc.position_error()[-100:].max() < 1e-3
    assert r_dsmc.position_error()[-1] > 0.05           # measured 0.089 m: no integral action


def test_ibc_integral_removes_constant_torque_offset():
    dist = {'torque': (0.02, 0.0, 0.0)}
    r_ibc = _hover(IBC(P, 0.01, reference_gains('ibc')), dist)
    r_dsmc = _hover(DSMC(P, 0.01, reference_gains('dsmc')), dist)
    assert r_ibc.position_error()[-1] < 1e-3            # measured 2e-11 m
    assert abs(r_ibc.att_ref[-1, 0] - r_ibc.x[-1, 6]) < 1e-5   # no roll tracking error left
    assert r_dsmc.position_error()[-1] > 3e-3           # measured 7 mm
    assert abs(r_dsmc.att_ref[-1, 0] - r_dsmc.x[-1, 6]) > 1e-3


def test_ibc_integral_is_clamped():
    c = IBC(P, 0.01, reference_gains('ibc', chi_max=[0.01] * 6))
    r = run_closed_loop(c, make_trajectory('hover'), 5.0, disturbance=lambda k, t: {'force': (0.2, 0.0, 0.0)})
    assert np.all(np.isfinite(r.x))
    assert np.all(np.abs(c.chi) <= 0.01 + 1e-15)


@pytest.mark.parametrize('mode,gains,msg', [
    ('smc', {'lambda': [1, 2, 3]}, "'lambda' needs 6 values"),
    ('smc', {'k': [1, 1, 1, 1, 1, -1]}, "'k' must be >= 0"),
    ('smc', {'phi': [1, 1, 0, 1, 1, 1]}, "'phi' must be > 0"),
    ('smc', {'eta': [1, 1, 1, 1, 1, float('nan')]}, "'eta' must be finite"),
    ('smc', {'gain': 1}, 'unknown smc gain'),
    ('ibc', {'c1': [1, 1, 1, 1, 1, 0]}, "'c1' must be > 0"),
    ('ibc', {'c2': [1] * 5}, "'c2' needs 6 values"),
    ('ibc', {'lambda': [1, 1, 1, 1, 1, -1]}, "'lambda' must be >= 0"),
    ('ibc', {'chi_max': [1, 1, 1, 1, 1, float('inf')]}, "'chi_max' must be finite"),
    ('ibc', {'int_band': [0] * 6}, "'int_band' must be > 0"),
    ('ibc', {'rate_filter_tau': -1}, "'rate_filter_tau' must be >= 0"),
    ('ibc', {'max_tilt_deg': 95}, "'max_tilt_deg' must be in"),
    ('ibc', {'k': [1] * 6}, 'unknown ibc gain'),
])
def test_bad_gains_are_rejected_with_the_key(mode, gains, msg):
    with pytest.raises(ValueError, match=msg):
        CLASSES[mode](P, 0.01, {**reference_gains(mode), **gains})

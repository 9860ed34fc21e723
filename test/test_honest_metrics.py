"""Honest measurements: the MPC's own first input before clipping in the step status,
ARMSE against the common flatness reference, PSMC's terminal-band share, rescue counts."""
import numpy as np
import pytest

from quad_psmc.campaign.engine import Campaign, Options
from quad_psmc.campaign.runner import run_task
from quad_psmc.campaign.spec import build_plan
from quad_psmc.core.step import PER_STEP_KEYS, STATUS_KEYS, U_RAW_KEYS, status_values
from quad_psmc.io.config import RESCUE_GAIN_SET, gain_set
from quad_psmc.io.inproc import rescue_controller
from quad_psmc.io.config import quad_params


def test_status_values_expand_u_raw_into_per_step_keys():
    v = status_values({'u_raw': np.array([1.0, 2.0, 3.0, 4.0]), 'fallback': None, 'other': 1})
    assert {k: v[k] for k in U_RAW_KEYS} == dict(zip(U_RAW_KEYS, [1.0, 2.0, 3.0, 4.0]))
    assert 'other' not in v and 'u_raw' not in v and v['fallback'] is None
    assert set(U_RAW_KEYS) <= set(PER_STEP_KEYS) and 'u_raw' in STATUS_KEYS
    assert status_values({'u_raw': None}) == {}


def test_rescue_uses_the_hand_set():
    assert RESCUE_GAIN_SET == 'hand'
    r = rescue_controller(quad_params(), 0.01)
    assert r.saturate and list(r.lam) == gain_set('hand', 'dsmc')['lambda']


def _run(mode, duration=0.3):
    plan = build_plan(['case1_figure8'], [mode], ['hand'], [0], {'duration': duration})
    c = Campaign(plan, '/nonexistent', Options())
    return run_task(c.task(plan.specs[0]))


@pytest.mark.timeout(600)
def test_psmc_run_reports_raw_input_band_share_and_common_armse():
    r = _run('psmc')
    m = r['metrics']
    assert r['status'] == 'finished', r['reason']
    assert m['u_raw_steps'] == m['steps']
    assert 'bound_violations_raw' in m and 0.0 <= m['terminal_band_share'] <= 1.0
    # PSMC's own attitude reference IS the flatness map of the reference: the two ARMSE agree
    assert m['armse_common_deg'] == pytest.approx(m['armse_deg'], rel=0.02)


def test_dsmc_run_has_common_armse_and_no_raw_input():
    m = _run('dsmc')['metrics']
    assert 'armse_common_deg' in m and 'u_raw_steps' not in m and 'terminal_band_share' not in m
    assert m['armse_common_deg'] != pytest.approx(m['armse_deg'], rel=0.02)   # its own reference is its command
    assert m['rescues'] == 0

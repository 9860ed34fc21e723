"""The shared closed-loop step (core/step.py, docs/model.md §4 and §6) with stand-in laws: which
law flies, what preview it is handed, when a hover is held, what is counted and reported. The
expected values are written here, not taken from the step."""
import math

import numpy as np
import pytest

from quad_psmc.controllers.base import ControlOutput
from quad_psmc.core.reference import Preview
from quad_psmc.core.step import (LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, U_RAW_KEYS, ControlStep, DomainLimits,
                                 status_values)

DT = 0.01


class Law:
    """A stand-in law: records what it was handed, returns a fixed command."""

    needs_domain, preview_step = False, None

    def __init__(self, u=(5.0, 0.1, -0.2, 0.03), att=(0.01, -0.02, 0.3), info=None, horizon=0,
                 needs_domain=None, preview_step=None):
        self.u, self.att, self.info, self.horizon = np.array(u), np.array(att), dict(info or {}), horizon
        if needs_domain is not None:
            self.needs_domain = needs_domain
        if preview_step is not None:
            self.preview_step = preview_step
        self.calls = []

    def compute(self, x, ref):
        self.calls.append((np.array(x), ref))
        return ControlOutput(self.u.copy(), self.att.copy(), dict(self.info))


def preview(n=41, h=DT, t0=2.0):
    t = t0 + h * np.arange(n)
    pos = np.column_stack([t, 2 * t, -t])
    return Preview(t, pos, np.ones((n, 3)), np.zeros((n, 3)), 0.1 * t, np.full(n, 0.1))


def state(phi=0.0, theta=0.0, dphi=0.0, dtheta=0.0, dpsi=0.0):
    x = np.zeros(12)
    x[[0, 2, 4]] = [1.0, 2.0, 3.0]
    x[6], x[7], x[8], x[9], x[11] = phi, dphi, theta, dtheta, dpsi
    return x


def test_status_values_by_hand():
    info = {'solver_status': 'Solve_Succeeded', 'iterations': 3, 'fallback': None, 'x_plan': [1, 2],
            'u_raw': np.array([[5.5], [0.1], [-0.2], [0.0]]), 'saturated': True}
    out = status_values(info)
    assert out == {'solver_status': 'Solve_Succeeded', 'iterations': 3, 'fallback': None, 'saturated': True,
                   'u_raw_T': 5.5, 'u_raw_tau_x': 0.1, 'u_raw_tau_y': -0.2, 'u_raw_tau_z': 0.0}
    assert all(type(out[k]) is float for k in U_RAW_KEYS)
    assert status_values({'u_raw': None, 'fallbacks_total': 2}) == {'fallbacks_total': 2}
    assert status_values({'terminal_band_active': False}) == {'terminal_band_active': False}
    assert status_values({'compute_time_ms': 1.0}) == {}


def test_domain_limits_by_hand():
    lim = DomainLimits()
    assert (lim.max_tilt_rad, lim.max_rate_rad_s) == (1.5, 30.0)          # docs/model.md §6
    assert lim.contains(state(phi=1.49, theta=-1.49, dphi=29.9, dtheta=-29.9, dpsi=29.9))
    for kw in ({'phi': 1.5}, {'phi': -1.5}, {'theta': 1.5}, {'theta': -1.6}, {'dphi': 30.0},
               {'dtheta': -30.0}, {'dpsi': 30.0}, {'dpsi': -31.0}):
        assert not lim.contains(state(**kw)), kw                            # the limits are outside
    x = state()
    x[[0, 1, 2, 3, 4, 5, 10]] = 1e3                                         # positions, speeds, yaw: free
    assert lim.contains(x)
    small = DomainLimits(0.5, 2.0)
    assert small.contains(state(phi=0.49, dphi=1.99)) and not small.contains(state(theta=0.5))
    assert not small.contains(state(dtheta=2.0))
    assert DomainLimits(3.2, 1e-3).contains(state(phi=3.1))
    for bad in ((0.0, 30.0), (-1.0, 30.0), (3.3, 30.0), (1.5, 0.0), (1.5, -1.0)):
        with pytest.raises(ValueError):
            DomainLimits(*bad)


def test_the_law_flies_on_its_own_preview():
    law = Law(horizon=4, preview_step=0.05, info={'iterations': 2})
    step = ControlStep(law, hover_thrust=4.9, dt=DT)
    ref = preview()
    out = step(state(), ref)
    x, seen = law.calls[0]
    assert x.tolist() == state().tolist() and x.dtype == float
    assert np.allclose(seen.t, 2.0 + 0.05 * np.arange(5)) and len(seen) == 5      # horizon + 1 rows
    assert np.allclose(seen.pos[:, 1], 2 * seen.t)
    assert out.u.tolist() == [5.0, 0.1, -0.2, 0.03] and out.attitude_ref.tolist() == [0.01, -0.02, 0.3]
    assert (out.level, out.message, out.info, out.rescued, out.safe_hold) == (LEVEL_OK, '', {'iterations': 2},
                                                                              False, False)
    assert 0 < out.compute_s < 0.5 and step.safe_holds == 0 and step.rescues == 0   # a wall time, seconds
    plain = Law(horizon=2)                                    # no preview_step: the loop's own step
    ControlStep(plain, 4.9, DT)(state(), ref)
    assert np.allclose(plain.calls[0][1].t, [2.0, 2.01, 2.02])


def test_a_fallback_is_a_warning():
    out = ControlStep(Law(info={'fallback': 'last_plan'}), 4.9, DT)(state(), preview())
    assert out.level == LEVEL_WARN and out.info['fallback'] == 'last_plan' and not out.safe_hold
    assert ControlStep(Law(info={'fallback': None}), 4.9, DT)(state(), preview()).level == LEVEL_OK


@pytest.mark.parametrize('where', ['state', 'reference', 'output u', 'output attitude'])
def test_untrusted_numbers_hold_a_hover(where):
    law = Law(u=(math.nan, 0, 0, 0) if where == 'output u' else (5.0, 0, 0, 0),
              att=(0, math.inf, 0) if where == 'output attitude' else (0, 0, 0))
    step = ControlStep(law, hover_thrust=4.9, dt=DT)
    x, ref = state(), preview()
    if where == 'state':
        x[3] = math.nan
    if where == 'reference':
        ref.acc[7, 2] = math.inf
    out = step(x, ref)
    assert out.u.tolist() == [4.9, 0.0, 0.0, 0.0] and out.attitude_ref.tolist() == [0.0, 0.0, 0.0]
    assert out.level == LEVEL_ERROR and out.safe_hold and not out.rescued and out.info == {}
    assert out.message == ('non-finite state or reference' if where in ('state', 'reference')
                           else 'controller output non-finite')
    assert len(law.calls) == (0 if where in ('state', 'reference') else 1)
    assert step.safe_holds == 1 and step.rescues == 0
    out.u[0] = 0.0                                            # each hold is a fresh array
    assert step(x, ref).u[0] == 4.9 and step.safe_holds == 2


def test_the_rescue_flies_outside_the_domain():
    law, rescue = Law(needs_domain=True, horizon=3), Law(u=(9.0, 1.0, 1.0, 0.0), att=(0.2, 0.2, 0.0))
    step = ControlStep(law, 4.9, DT, rescue=rescue, limits=DomainLimits(1.0, 10.0))
    out = step(state(phi=1.2), preview())
    assert len(law.calls) == 0 and len(rescue.calls) == 1
    assert rescue.calls[0][0].tolist() == state(phi=1.2).tolist()                   # the state it is handed
    assert len(rescue.calls[0][1]) == 1 and rescue.calls[0][1].t[0] == 2.0        # this step's row only
    assert out.u.tolist() == [9.0, 1.0, 1.0, 0.0] and out.attitude_ref.tolist() == [0.2, 0.2, 0.0]
    assert (out.level, out.message, out.info, out.rescued, out.safe_hold) == (
        LEVEL_WARN, 'state outside the OCP domain: DSMC', {'fallback': 'dsmc'}, True, False)
    assert step.rescues == 1 and step.safe_holds == 0
    step(state(dpsi=-12.0), preview())
    assert step.rescues == 2
    back = step(state(phi=0.9), preview())                    # inside again: the law flies
    assert not back.rescued and len(law.calls) == 1 and step.rescues == 2


@pytest.mark.parametrize('needs_domain, rescue', [(None, True), (False, True), (True, False)])
def test_no_rescue_without_a_rescue_law_or_a_domain(needs_domain, rescue):
    law, res = Law(needs_domain=needs_domain), Law(u=(9.0, 0, 0, 0))
    step = ControlStep(law, 4.9, DT, rescue=res if rescue else None)
    out = step(state(phi=2.0), preview())
    assert len(law.calls) == 1 and len(res.calls) == 0 and not out.rescued and step.rescues == 0
    assert out.u[0] == 5.0

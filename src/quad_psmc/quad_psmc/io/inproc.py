"""A scenario's run in process, built by name exactly as the graph's nodes build it: the gain set
read here (io), the law from the registry, the controller node's rescue (saturated DSMC of the
hand set) and domain limits, the plant's Table 1 parameters. Tests and campaigns use this so
that "the graph equals the in-process loop" holds for every run, tumbling ones included."""
from __future__ import annotations

from quad_psmc.controllers import make_controller, rescue_law
from quad_psmc.core.model import QuadParams
from quad_psmc.core.simulation import SimResult, run_scenario_in_process
from quad_psmc.core.step import DomainLimits
from quad_psmc.io.config import gain_set, quad_params, rescue_dsmc_gains


def rescue_controller(params: QuadParams, dt: float):
    """The controller node's rescue law: DSMC with the hand set's gains, saturated to eq. 28."""
    return rescue_law(params, dt, rescue_dsmc_gains())


def build_controller(mode: str, gain_set_name: str, params: QuadParams, dt: float, overrides: dict | None = None):
    """The law ``mode`` with the gains of ``gain_set_name`` and ``overrides`` on top."""
    return make_controller(mode, params, dt, {**gain_set(gain_set_name, mode), **(overrides or {})})


def run_in_process(scenario: dict, mode: str, gain_set_name: str = 'tuned', gain_overrides: dict | None = None,
                   params: QuadParams | None = None, duration: float | None = None,
                   limits: DomainLimits | None = None, stop_when=None) -> SimResult:
    """``scenario`` (a loaded scenario dict) flown by ``mode`` as ``run_scenario.sh`` would fly it."""
    params = params or quad_params()
    dt = scenario['dt']
    ctrl = build_controller(mode, gain_set_name, params, dt, gain_overrides)
    return run_scenario_in_process(scenario, ctrl, params, duration, rescue=rescue_controller(params, dt),
                                   limits=limits, stop_when=stop_when)

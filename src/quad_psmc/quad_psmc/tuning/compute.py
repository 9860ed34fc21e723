"""The MPCs' per-step compute cost, measured as CPU time so that a shared machine's load does not
decide which structures are admissible (the runs' own ``compute_time_ms`` is wall time: on a
2-core machine at load 18 the hand set's RTI step took a p99 of 14-74 ms against about 3 ms quiet).

``step_cpu_ms`` flies a structure (the gains of the trial that first flies it) on a short
in-process run of ``table3_line`` and returns the p99 over its steps of the law's CPU time per
call (``time.thread_time``), after a warm-up that includes building and loading the solver.
"""
from __future__ import annotations

import time

import numpy as np

from quad_psmc.controllers import FALLBACK_DSMC_MODES, make_controller, rescue_law
from quad_psmc.core.simulation import run_scenario_in_process
from quad_psmc.io.config import RESCUE_GAIN_SET, gain_set, quad_params, rescue_dsmc_gains
from quad_psmc.io.scenario import load_scenario

SCENARIO, SECONDS, WARMUP_STEPS = 'table3_line', 3.0, 20


class _CpuTimed:
    """Wraps a law and keeps the CPU time of each ``compute`` call (s)."""

    def __init__(self, ctrl):
        self._ctrl = ctrl
        self.cpu_s: list[float] = []

    def __getattr__(self, name):
        return getattr(self._ctrl, name)

    def compute(self, x, ref):
        t0 = time.thread_time()
        out = self._ctrl.compute(x, ref)
        self.cpu_s.append(time.thread_time() - t0)
        return out


def step_cpu_ms(mode: str, gains: dict, seconds: float = SECONDS, warmup: int = WARMUP_STEPS) -> float:
    """p99 over the steps after ``warmup`` of the law's CPU time per step (ms) on ``SCENARIO``."""
    s = load_scenario(SCENARIO)
    params = quad_params()
    g = dict(gains)
    if mode in FALLBACK_DSMC_MODES:     # as io.config.gain_set builds an MPC's gains
        g.setdefault('fallback_dsmc', gain_set(RESCUE_GAIN_SET, 'dsmc'))
    law = _CpuTimed(make_controller(mode, params, s['dt'], g))
    rescue = rescue_law(params, s['dt'], rescue_dsmc_gains())
    run_scenario_in_process(s, law, params, duration=seconds, rescue=rescue)
    cpu = np.asarray(law.cpu_s[warmup:], float)
    return float(np.percentile(cpu, 99) * 1e3) if len(cpu) else float('nan')

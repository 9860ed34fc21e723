"""In-process closed loop (no ROS): the same plant, trajectory and controller objects the nodes
wrap, stepped in one Python loop. Used by the tests and as the reference the ROS graph must match.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .controllers.base import Controller
from .model import Plant, QuadParams
from .trajectories import Trajectory


@dataclass
class SimResult:
    t: np.ndarray          # (n,)
    x: np.ndarray          # (n, 12) paper state at each step
    ref_pos: np.ndarray    # (n, 3)
    ref_yaw: np.ndarray    # (n,)
    u_cmd: np.ndarray      # (n, 4)
    u_applied: np.ndarray  # (n, 4)
    att_ref: np.ndarray    # (n, 3)
    compute_s: np.ndarray  # (n,)

    def position_error(self) -> np.ndarray:
        return np.linalg.norm(self.ref_pos - self.x[:, [0, 2, 4]], axis=1)

    def prmse_cm(self) -> float:
        return float(100 * np.sqrt(np.mean(self.position_error() ** 2)))


def run_closed_loop(controller: Controller, trajectory: Trajectory, duration: float,
                    params: QuadParams | None = None, x0=None, dt: float = 0.01,
                    substeps: int = 10, disturbance=None) -> SimResult:
    """Simulate ``duration`` seconds. ``disturbance(k, t)`` may return a dict of
    ``Plant.step`` keyword arguments (force, torque, mass, inertia, input_disturbance)."""
    params = params or QuadParams()
    plant = Plant(params, dt=dt, substeps=substeps)
    plant.set_paper_state(np.zeros(12) if x0 is None else x0)
    n = int(round(duration / dt))
    nh = controller.horizon + 1
    out = {k: [] for k in ('t', 'x', 'ref_pos', 'ref_yaw', 'u_cmd', 'u_applied', 'att_ref', 'compute_s')}
    for k in range(n):
        t = k * dt
        x = plant.paper_state
        ref = trajectory.preview(t, nh, getattr(controller, 'preview_step', dt))
        t0 = time.perf_counter()
        res = controller.compute(x, ref)
        out['compute_s'].append(time.perf_counter() - t0)
        kwargs = disturbance(k, t) if disturbance else {}
        applied = plant.step(res.u, **kwargs)
        out['t'].append(t)
        out['x'].append(x)
        out['ref_pos'].append(ref.pos[0])
        out['ref_yaw'].append(ref.yaw[0])
        out['u_cmd'].append(res.u)
        out['u_applied'].append(applied)
        out['att_ref'].append(res.attitude_ref)
    return SimResult(**{k: np.asarray(v, dtype=float) for k, v in out.items()})


def scenario_disturbance(scenario: dict, params: QuadParams):
    """The plant-side disturbances of a loaded scenario (``quad_psmc.scenario.load_scenario``) as a
    ``disturbance(k, t)`` callable for ``run_closed_loop``: the same objects the nodes use."""
    from .disturbances import UncertaintySchedule, WindCoupling
    wind = coupling = unc = None
    w = dict(scenario.get('wind') or {})
    if w:
        coupling = WindCoupling(**{k: w.pop(k) for k in ('force_gain', 'torque_gain') if k in w})
        wind = _wind_source(w, scenario)
    if scenario.get('uncertainty'):
        unc = UncertaintySchedule(**scenario['uncertainty'], seed=scenario['seed'])
    inertia = (params.Ix, params.Iy, params.Iz)

    def disturbance(k, t):
        out = {}
        if wind is not None:
            out['force'], out['torque'] = coupling.wrench(wind.step())
        if unc is not None:
            out.update(unc.at(t, params.m, inertia))
        return out
    return disturbance


def _wind_source(w: dict, scenario: dict):
    """The gusts of a scenario's ``wind``: the samples of an earlier bag (``from_bag``, read by
    ``scenario.load_scenario`` into ``recorded``) or the seeded Dryden model."""
    if 'from_bag' in w:
        if 'recorded' not in w:
            raise ValueError('wind.from_bag: load the scenario with quad_psmc.scenario.load_scenario '
                             '(it reads the recorded gusts)')
        return w['recorded'].restart()
    from .dryden import DrydenParams, DrydenWind
    return DrydenWind(DrydenParams.from_dict({**w, 'seed': scenario['seed'], 'dt': scenario['dt']}))


def run_scenario_in_process(scenario: dict, controller: Controller, params: QuadParams | None = None,
                            duration: float | None = None) -> SimResult:
    """A scenario file's run without ROS (same trajectory, initial state, wind and uncertainty)."""
    from .trajectories import make_trajectory
    params = params or QuadParams()
    traj = make_trajectory(**scenario['trajectory'])
    return run_closed_loop(controller, traj, duration or scenario['duration'], params,
                           x0=np.asarray(scenario['initial_state']), dt=scenario['dt'],
                           substeps=scenario['substeps'], disturbance=scenario_disturbance(scenario, params))

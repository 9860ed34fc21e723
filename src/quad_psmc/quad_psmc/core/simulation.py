"""In-process closed loop (no ROS): the same plant, trajectory, disturbance and controller objects
the nodes wrap, and the same control step (``core.step.ControlStep``), in one Python loop. Used
by the tests, the campaigns and as the reference the ROS graph must match."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quad_psmc.core.disturbances import UncertaintySchedule, WindCoupling
from quad_psmc.core.estimator import odom_paper_state
from quad_psmc.core.model import Plant, QuadParams
from quad_psmc.core.realism import IDEAL, RealismProfile
from quad_psmc.core.state import POS
from quad_psmc.core.step import ControlStep, DomainLimits
from quad_psmc.core.trajectories import Trajectory, make_trajectory
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind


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
    rescued: np.ndarray    # (n,) bool: the rescue controller flew this step
    safe_hold: np.ndarray  # (n,) bool: a hover command was held (non-finite input or output)
    stopped: str | None = None   # why the run ended early (``stop_when``), else None
    # with a realism profile's sensors (else None): the true /quad/twist (world velocity, body
    # rates), the sensor messages' doubles (pose 7, twist 6) and the estimator's /quad/odom (85)
    twist: np.ndarray | None = None
    sensor_pose: np.ndarray | None = None
    sensor_twist: np.ndarray | None = None
    odom: np.ndarray | None = None
    #: per step, what the controller node would publish as its status: (level, message, info)
    status: list = field(default_factory=list)

    def position_error(self) -> np.ndarray:
        return np.linalg.norm(self.ref_pos - self.x[:, POS], axis=1)

    def prmse_cm(self) -> float:
        return float(100 * np.sqrt(np.mean(self.position_error() ** 2)))

    @property
    def rescues(self) -> int:
        return int(self.rescued.sum())


_FIELDS = ('t', 'x', 'ref_pos', 'ref_yaw', 'u_cmd', 'u_applied', 'att_ref', 'compute_s', 'rescued', 'safe_hold')


class RealismLoop:
    """The sensors and the estimator of a realism profile inside the loop, step by step, in the
    order the node graph takes: the plant's sensor messages of step k, the estimate of step k, the
    controller's command, which the estimator then learns. Keeps what the bag would hold."""

    def __init__(self, realism: RealismProfile, params: QuadParams, dt: float, substeps: int, seed: int):
        self.realism = realism
        self.sensors = realism.make_sensors(dt, seed)
        self.estimator = realism.make_estimator(params, dt, substeps)
        self.rows = {k: [] for k in ('twist', 'sensor_pose', 'sensor_twist', 'odom')}

    def state(self, plant: Plant, x: np.ndarray) -> np.ndarray:
        """The state the controller gets at this step (``x``: the true one, as decoded from pose and twist)."""
        if self.sensors is None:
            return x
        s = plant.s
        m = self.sensors.measure(s)
        self.rows['twist'].append(s[3:6] + s[9:12])
        self.rows['sensor_pose'].append(m.pose)
        self.rows['sensor_twist'].append(m.twist)
        if self.estimator is None:
            return x
        odom = self.estimator.step(m).odom()
        self.rows['odom'].append(odom)
        return odom_paper_state(odom) if self.realism.state_source == 'estimate' else x

    def command(self, u) -> None:
        if self.estimator is not None:
            self.estimator.command(u)

    def arrays(self) -> dict:
        return {k: np.asarray(v, dtype=float) if v else None for k, v in self.rows.items()}


def run_closed_loop(controller, trajectory: Trajectory, duration: float,
                    params: QuadParams | None = None, x0=None, dt: float = 0.01,
                    substeps: int = 10, disturbance=None, rescue=None, limits: DomainLimits | None = None,
                    stop_when=None, realism: RealismProfile | None = None, seed: int = 0) -> SimResult:
    """Simulate ``duration`` seconds. ``disturbance(k, t)`` may return a dict of ``Plant.step``
    keyword arguments (force, torque, mass, inertia, input_disturbance). ``rescue`` (and
    ``limits``) as in ``ControlStep``: pass the controller node's rescue to reproduce the graph.
    ``stop_when(t, x, ref_pos)`` may return a reason to stop before step k (recorded in ``stopped``).
    ``realism``: actuators, sensors (seeded with ``seed``) and estimator (default: the paper's ideal
    loop); an estimator that diverges raises ``core.estimator.EstimatorDiverged``."""
    params = params or QuadParams()
    realism = realism or IDEAL
    plant = Plant(params, dt=dt, substeps=substeps, actuators=realism.make_actuators(params, dt))
    plant.set_paper_state(np.zeros(12) if x0 is None else x0)
    step = ControlStep(controller, params.hover_thrust, dt, rescue, limits)
    loop = RealismLoop(realism, params, dt, substeps, seed)
    n = int(round(duration / dt))
    rows = controller.horizon + 1
    spacing = controller.preview_step or dt
    out = {k: [] for k in _FIELDS}
    status = []
    stopped = None
    for k in range(n):
        t = k * dt
        x = plant.measured_state   # what the controller node would decode from pose and twist
        ref = trajectory.preview(t, rows, spacing)
        if stop_when is not None and (stopped := stop_when(t, x, ref.pos[0])):
            break
        res = step(loop.state(plant, x), ref)
        loop.command(res.u)
        status.append((res.level, res.message, res.info))
        applied = plant.step(res.u, **(disturbance(k, t) if disturbance else {}))
        for key, value in (('t', t), ('x', x), ('ref_pos', ref.pos[0]), ('ref_yaw', ref.yaw[0]), ('u_cmd', res.u),
                           ('u_applied', applied), ('att_ref', res.attitude_ref), ('compute_s', res.compute_s),
                           ('rescued', res.rescued), ('safe_hold', res.safe_hold)):
            out[key].append(value)
    arrays = {k: np.asarray(v, dtype=bool if k in ('rescued', 'safe_hold') else float) for k, v in out.items()}
    return SimResult(**arrays, stopped=stopped, **loop.arrays(), status=status)


def scenario_disturbance(scenario: dict, params: QuadParams):
    """The plant-side disturbances of a loaded scenario (``quad_psmc.io.scenario.load_scenario``) as a
    ``disturbance(k, t)`` callable for ``run_closed_loop``: the same objects the nodes use."""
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
    ``io.scenario.load_scenario`` into ``recorded``) or the seeded Dryden model."""
    if 'from_bag' in w:
        if 'recorded' not in w:
            raise ValueError('wind.from_bag: load the scenario with quad_psmc.io.scenario.load_scenario '
                             '(it reads the recorded gusts)')
        return w['recorded'].restart()
    return DrydenWind(DrydenParams.from_dict({**w, 'seed': scenario['seed'], 'dt': scenario['dt']}))


def run_scenario_in_process(scenario: dict, controller, params: QuadParams | None = None,
                            duration: float | None = None, rescue=None, limits: DomainLimits | None = None,
                            stop_when=None) -> SimResult:
    """A scenario file's run without ROS (same trajectory, initial state, wind, uncertainty and
    realism profile, its sensors seeded with the scenario's seed)."""
    params = params or QuadParams()
    traj = make_trajectory(**scenario['trajectory'])
    realism = RealismProfile.from_dict(scenario['realism']) if scenario.get('realism') else None
    return run_closed_loop(controller, traj, duration or scenario['duration'], params,
                           x0=np.asarray(scenario['initial_state']), dt=scenario['dt'],
                           substeps=scenario['substeps'], disturbance=scenario_disturbance(scenario, params),
                           rescue=rescue, limits=limits, stop_when=stop_when, realism=realism,
                           seed=scenario['seed'])

"""Plant simulator node: the truth model (docs/model.md §2) stepping in lockstep or in real time.

Lockstep (default): at step k the plant publishes /clock, pose and twist stamped t_k, then
waits until the command for t_k (and the wind sample for t_k, and the recorder being no more
than ``recorder_window`` steps behind) has arrived before it integrates to t_{k+1}. The graph
is then deterministic and as fast as its slowest node. Nothing starts before every node named
in ``wait_for`` has announced on /sil/ready that its inputs are matched (DDS discovery).

Real time (``realtime:=true``): a 100 Hz wall-clock schedule with zero-order hold; a command
that has not arrived by the end of its period is a deadline miss (counted, reported).
"""
from __future__ import annotations

import json
import math
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from std_msgs.msg import String

from quad_psmc.ros import interface as ri
from quad_psmc.ros import wire
from quad_psmc.ros.realism_params import declare_realism_parameters
from quad_psmc.ros.timing_log import TimingLog, GcLog
from quad_psmc.core.disturbances import DEFAULT_FORCE_GAIN, DEFAULT_TORQUE_GAIN, UncertaintySchedule, WindCoupling
from quad_psmc.core.model import Plant, QuadParams

ROLES = ('controller', 'trajectory', 'recorder', 'wind', 'estimator')


class PlantNode(ri.SilNode):
    def __init__(self):
        super().__init__('plant')
        self.params: QuadParams = ri.declare_model_parameters(self)
        self._declare_parameters()
        self.realism = declare_realism_parameters(self)   # actuators and sensors (docs/realism.md)
        self.add_on_set_parameters_callback(self._on_set)
        self.sched_priority = ri.declare_sched_priority(self)

        param = self.get_parameter
        self.dt = float(param('dt').value)
        self.dt_ns = int(round(self.dt * ri.NS_PER_S))
        self.duration = float(param('duration').value)
        self.n_steps = int(round(self.duration / self.dt)) if self.duration > 0 else None
        x0 = np.asarray(param('initial_state').value, dtype=float)
        if x0.size != 12 or not np.all(np.isfinite(x0)):
            raise ValueError(f"'initial_state' needs 12 finite values, got {x0.size}")
        self.plant = Plant(self.params, dt=self.dt, substeps=int(param('substeps').value),
                           actuators=self.realism.make_actuators(self.params, self.dt))
        self.sensors = self.realism.make_sensors(self.dt, int(param('sensors.seed').value))
        self.plant.set_paper_state(x0)
        self.realtime = bool(param('realtime').value)
        self.recorder_window = int(param('recorder_window').value)
        self.heartbeat = param('heartbeat_file').value or None
        self._beat_at, self._beat_state, self._beat_k = 0.0, 'running', -1
        self.first_step_wall = None   # unix time of step 0, once the graph is ready
        self.wait_for = list(param('wait_for').value)
        bad = [r for r in self.wait_for if r not in ROLES]
        if bad:
            raise ValueError(f"'wait_for' has unknown role(s) {bad}; valid: {', '.join(ROLES)}")
        self.coupling = WindCoupling(param('wind_coupling.force_gain').value, param('wind_coupling.torque_gain').value)
        self.uncertainty = UncertaintySchedule(
            mass_window=tuple(param('uncertainty.mass_window').value), amplitude=param('uncertainty.amplitude').value,
            frequency=param('uncertainty.frequency').value, du_window=tuple(param('uncertainty.du_window').value),
            du=tuple(param('uncertainty.du').value), seed=param('uncertainty.seed').value,
            du_after_mixer=param('uncertainty.du_after_mixer').value,
            inertia_error=param('uncertainty.inertia_error').value, du_scale=param('uncertainty.du_scale').value,
            gamma=None if math.isnan(param('uncertainty.gamma').value) else param('uncertainty.gamma').value)

        q = ri.STEP_QOS
        self.pub_clock = self.create_publisher(Clock, ri.CLOCK, q)
        self.pub_pose = self.create_publisher(PoseStamped, ri.POSE, q)
        self.pub_twist = self.create_publisher(TwistStamped, ri.TWIST, q)
        self.pub_applied = self.create_publisher(WrenchStamped, ri.APPLIED, q)
        if self.sensors is not None:
            self.pub_sensor_pose = self.create_publisher(PoseStamped, ri.SENSOR_POSE, q)
            self.pub_sensor_twist = self.create_publisher(TwistStamped, ri.SENSOR_TWIST, q)
        self.pub_status = self.create_publisher(ri.DiagnosticArray, ri.RUN_STATUS, ri.LATCHED_QOS)
        self.cmds: dict[int, np.ndarray] = {}
        self.winds: dict[int, np.ndarray] = {}
        self.ready: dict[str, dict] = {}
        self.recorder_step = -1
        self.recorder_finished = False
        # per-step inputs are taken as bytes (ros/wire.py): no rclpy message object per step
        self.input_subs = {
            'controller': self.create_subscription(WrenchStamped, ri.CMD, self._on_cmd, q, raw=True),
            'wind': self.create_subscription(TwistStamped, ri.WIND, self._on_wind, q, raw=True),
            'recorder': self.create_subscription(String, ri.RECORDER_PROGRESS, self._on_progress, q, raw=True)}
        self.create_subscription(String, ri.READY, self._on_ready, ri.LATCHED_QOS)
        self.exit_code = 0
        self.misses = 0
        self.last_u = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self.applied = None
        # QUAD_PSMC_TIMING_DIR: per step, when the state went out and the command came in (wall)
        self.timing = TimingLog('plant', ('step', 'published', 'deadline', 'missed'))
        self.cmd_log = TimingLog('plant-cmd', ('stamp_ns', 'arrived'))   # every command, late ones too
        self.gc_log = GcLog('plant')      # off, like the timing log, without QUAD_PSMC_TIMING_DIR

    # -- callbacks --------------------------------------------------------------------------------

    def _declare_parameters(self):
        """Every run parameter, with its description and range (Table 1 is declared apart)."""
        d = ri.describe
        self.declare_parameter('duration', 10.0, d('simulated seconds to run (0 = until stopped)', 0.0, 86400.0))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('substeps', 5, d('RK4 substeps per control period', 1, 1000, integer=True,
                                                  read_only=True))
        self.declare_parameter('initial_state', [0.0] * 12,
                               d('initial paper state [x,xd,y,yd,z,zd,phi,phid,theta,thetad,psi,psid]',
                                 read_only=True))
        self.declare_parameter('realtime', False, d('run on a wall-clock timer instead of lockstep', read_only=True))
        self.declare_parameter('wait_for', ['controller', 'trajectory'],
                               d(f'roles that must be ready before step 0, of {list(ROLES)}', read_only=True))
        self.declare_parameter('start_timeout', 120.0, d('max seconds to wait for the graph', 1.0, 3600.0))
        self.declare_parameter('step_timeout', 5.0, d('lockstep: max seconds to wait for a step input', 0.1, 3600.0))
        self.declare_parameter('heartbeat_file', '', d('file written every 0.2 s (wall) while the plant runs: '
                                                       '"unix_time step dt duration state" (step -1: not started); '
                                                       'the run script\'s watchdog and progress line read it',
                                                       read_only=True))
        self.declare_parameter('recorder_window', 50, d('steps the plant may run ahead of the recorder', 1, 400,
                                                        integer=True))
        self.declare_parameter('wind_coupling.force_gain', list(DEFAULT_FORCE_GAIN),
                               d('gust force per m/s of gust velocity (N s/m), world x y z'))
        self.declare_parameter('wind_coupling.torque_gain', list(DEFAULT_TORQUE_GAIN),
                               d('gust torque per rad/s of gust rate (N m s), body x y z'))
        self.declare_parameter('uncertainty.mass_window', [0.0, 0.0], d('[t0, t1] of the mass/inertia variation'))
        self.declare_parameter('uncertainty.amplitude', 0.4, d('sinusoid amplitude of the variation', 0.0, 0.99))
        self.declare_parameter('uncertainty.frequency', 0.5, d('sinusoid frequency (rad/s)', 0.0, 100.0))
        self.declare_parameter('uncertainty.du_window', [0.0, 0.0], d('[t0, t1] of the input disturbance'))
        self.declare_parameter('uncertainty.du', [0.0, 0.0, 0.0, 0.0], d('additive input disturbance [T, tx, ty, tz]'))
        self.declare_parameter('uncertainty.du_after_mixer', False,
                               d('add du to the rotors\' wrench instead of to the command (see docs)'))
        self.declare_parameter('uncertainty.seed', 0, d('seed for gamma', 0, 2**31 - 1, integer=True))
        self.declare_parameter('uncertainty.inertia_error', 0.0,
                               d('inertia offset e: I~ = (1 + a sin(f t) + e) I in the mass window', -0.9, 10.0))
        self.declare_parameter('uncertainty.du_scale', 1.0, d('factor on du in the du window', -100.0, 100.0))
        self.declare_parameter('sensors.seed', 0, d('seed of the sensor noise', 0, 2**31 - 1, integer=True,
                                                    read_only=True))
        self.declare_parameter('uncertainty.gamma', float('nan'),
                               d('mass offset gamma; NaN: drawn from U(-0.125, 0.125) with the seed'))

    def _on_set(self, params):
        for p in params:
            if p.name.startswith(('wind_coupling.', 'uncertainty.')):
                return SetParametersResult(successful=False, reason=f"'{p.name}' is fixed once the plant runs")
        return SetParametersResult(successful=True)

    def _on_cmd(self, data):
        ns, u = wire.wrench_u(data)
        self.cmds[ns] = u
        if self.timing.on:
            self.cmd_log.add(ns, time.monotonic())

    def _on_wind(self, data):
        ns, gust = wire.TWIST.decode(data)
        self.winds[ns] = gust

    def _on_ready(self, m):
        info = ri.parse_ready(self, m)
        if info is not None:
            self.ready[info['role']] = info

    def _on_progress(self, data):
        info = json.loads(wire.string(data))
        self.recorder_step = max(self.recorder_step, int(info.get('step', -1)))
        self.recorder_finished = self.recorder_finished or bool(info.get('finished'))

    def _beat(self, k=-1, force=False, state='running'):
        """Write the heartbeat file (at most every 0.2 s wall, and on a change of state):
        '<unix time> <step> <dt> <duration> <state> <unix time of step 0>' (the last is '-' before
        the run starts). run_scenario.sh's progress line reads the step and the real-time factor
        (from the two times, so it is right however late the watcher starts reading), its watchdog
        the file's age, and 'ended' once the run is over (then the plant only lingers and exits,
        which may take longer than a step on a loaded machine)."""
        now = time.monotonic()
        if self.heartbeat and (force or now - self._beat_at > 0.2 or state != self._beat_state):
            self._beat_at, self._beat_state, self._beat_k = now, state, k
            try:
                with open(self.heartbeat, 'w') as f:
                    first = f'{self.first_step_wall:.3f}' if self.first_step_wall else '-'
                    f.write(f'{time.time():.3f} {k} {self.dt:g} {self.duration:g} {state} {first}\n')
            except OSError:   # a full disk: the file's mtime is the beat; the recorder names the error
                pass

    # -- the run ------------------------------------------------------------------------------------
    def _wait_for_graph(self, executor):
        t0 = time.monotonic()
        limit = float(self.get_parameter('start_timeout').value)
        while True:
            # every role announced itself, and this node's own inputs from them are matched too
            missing = [r for r in self.wait_for if r not in self.ready
                       or (r in self.input_subs and self.input_subs[r].get_publisher_count() == 0)]
            state_read = self.pub_pose.get_subscription_count() > 0 or (   # by the controller, or the estimator
                self.sensors is not None and self.pub_sensor_pose.get_subscription_count() > 0)
            if not missing and (state_read or 'controller' not in self.wait_for):
                break
            if time.monotonic() - t0 > limit:
                raise ri.FatalNodeError(f'graph not ready after {limit:.0f} s: waiting for {", ".join(missing)}')
            if ri.stop_requested():
                raise ri.FatalNodeError(f'{ri.stop_requested()} before the run started', code=130)
            executor.spin_once(timeout_sec=0.05)
            self._beat()
        self.startup_s = time.monotonic() - t0
        self.first_step_wall = time.time()
        self.get_logger().info(f'graph ready after {self.startup_s:.2f} s ({", ".join(self.wait_for)}); '
                               f'{"real time" if self.realtime else "lockstep"} run of '
                               f'{self.duration:g} s starts')

    def _publish_state(self, k):
        ns = k * self.dt_ns
        x = self.plant.s
        # the controller's inputs first: they are on the lockstep's critical path; the rest
        # (clock, the previous step's applied wrench) goes out while the controller computes
        self.pub_pose.publish(wire.pose(ns, x[0:3], x[6:9]))
        self.pub_twist.publish(wire.twist(ns, x[3:6], x[9:12]))
        if self.sensors is not None:          # what the motion capture and the gyro report
            m = self.sensors.measure(x)
            self.pub_sensor_pose.publish(wire.POSE.encode(ns, m.pose))
            self.pub_sensor_twist.publish(wire.TWIST.encode(ns, m.twist))
        self.pub_clock.publish(wire.clock(ns))
        if self.applied is not None:
            self.pub_applied.publish(wire.wrench(*self.applied))
            self.applied = None

    def _missing(self, ns, k):
        out = []
        if ns not in self.cmds:
            out.append(('controller', ri.CMD))
        if 'wind' in self.wait_for and ns not in self.winds:
            out.append(('wind', ri.WIND))
        if 'recorder' in self.wait_for and self.recorder_step < k - self.recorder_window:
            out.append(('recorder', ri.RECORDER_PROGRESS))
        return out

    def _advance(self, k, u):
        ns = k * self.dt_ns
        t = k * self.dt
        kwargs = {}
        wind = self.winds.pop(ns, None)
        if wind is not None and not all(math.isfinite(v) for v in wind):
            raise ri.FatalNodeError(f'non-finite wind sample {list(wind)} at step {k} (t={t:.2f} s) '
                                    f'from wind ({ri.WIND})')
        if wind is not None:
            kwargs['force'], kwargs['torque'] = self.coupling.wrench(wind)
        if self.uncertainty.active:
            kwargs.update(self.uncertainty.at(t, self.params.m, (self.params.Ix, self.params.Iy, self.params.Iz)))
        if not np.all(np.isfinite(u)):
            raise ri.FatalNodeError(f'non-finite command {u.tolist()} at step {k} (t={t:.2f} s) '
                                    f'from controller ({ri.CMD})')
        self.applied = (ns, self.plant.step(u, **kwargs))
        self.last_u = u

    def run(self, executor):
        self._wait_for_graph(executor)
        k = 0
        step_timeout = float(self.get_parameter('step_timeout').value)
        t_start = time.monotonic()
        reason, level = 'finished', ri.DIAG_OK
        self.wait_s = self.work_s = 0.0
        t_mark = t_start
        try:
            while self.n_steps is None or k < self.n_steps:
                if ri.stop_requested():
                    raise ri.FatalNodeError(f'stopped by {ri.stop_requested()} at step {k}', code=130)
                ns = k * self.dt_ns
                self._beat(k)
                t_pub = time.monotonic()
                self._publish_state(k)
                missed, deadline = False, math.nan
                if self.realtime:
                    deadline = t_start + (k + 1) * self.dt
                    while ns not in self.cmds and time.monotonic() < deadline:
                        executor.spin_once(timeout_sec=max(0.0, deadline - time.monotonic()))
                    u = self.cmds.pop(ns, None)
                    for late in [s for s in self.cmds if s < ns]:
                        del self.cmds[late]
                    if u is None:
                        self.misses += 1
                        missed = True
                        u = self.last_u
                    rest = deadline - time.monotonic()
                    if rest > 0:
                        time.sleep(rest)
                else:
                    t_wait = time.monotonic()
                    self.work_s += t_wait - t_mark
                    while True:
                        missing = self._missing(ns, k)
                        if not missing:
                            break
                        if ri.stop_requested():
                            raise ri.FatalNodeError(f'stopped by {ri.stop_requested()} at step {k}', code=130)
                        if time.monotonic() - t_wait > step_timeout:
                            who = ', '.join(f'{role} ({topic})' for role, topic in missing)
                            raise ri.FatalNodeError(f'lockstep stalled at step {k} (t={k * self.dt:.2f} s): '
                                                    f'no input from {who} within {step_timeout:g} s')
                        executor.spin_once(timeout_sec=0.1)
                        self._beat(k)
                    u = self.cmds.pop(ns)
                    t_mark = time.monotonic()
                    self.wait_s += t_mark - t_wait
                if self.timing.on:
                    self.timing.add(k, t_pub, deadline, int(missed))
                self._advance(k, u)
                k += 1
        except (ri.FatalNodeError, FloatingPointError) as exc:
            reason, level = str(exc), ri.DIAG_ERROR
            self.exit_code = getattr(exc, 'code', 1)
        wall = time.monotonic() - t_start
        if self.applied is not None:  # the last step's applied wrench (no state t_N: nothing answers it)
            self.pub_applied.publish(wire.wrench(*self.applied))
            self.applied = None
        values = {'steps': k, 'sim_time_s': k * self.dt, 'wall_time_s': wall,
                  'speed_x_realtime': (k * self.dt / wall) if wall > 0 else math.inf,
                  'startup_s': self.startup_s, 'first_step_unix_s': self.first_step_wall,
                  'process_start_unix_s': ri.process_start_unix_s(), 'deadline_misses': self.misses,
                  'sched_priority': self.sched_priority,
                  'mode': 'realtime' if self.realtime else 'lockstep',
                  'lockstep_wait_s': self.wait_s, 'lockstep_work_s': self.work_s}
        self.pub_status.publish(ri.make_diagnostics(k * self.dt_ns, 'plant', level, reason, values))
        log = self.get_logger().info if level == ri.DIAG_OK else self.get_logger().error
        log(f'{reason}: {k} steps, {k * self.dt:.2f} s simulated in {wall:.2f} s '
            f'({values["speed_x_realtime"]:.1f}x real time), {self.misses} deadline misses; '
            f'waited {self.wait_s:.2f} s for inputs, worked {self.work_s:.2f} s')
        self._beat(k, force=True, state='ended')   # the last step, at once
        self._linger(executor, k)
        # the recorder's bag holds every message of the run: no acknowledgement wait at exit
        self.delivered = self.recorder_finished
        if level != ri.DIAG_OK:
            raise ri.FatalNodeError(reason, code=self.exit_code)

    def close(self):
        """node_main calls this at exit: the timing log (if asked for) goes to disk. The heartbeat
        then says 'closed' after a run that ended well: every file of this node is complete, and
        what is left is rclpy's clean-up (the graph runner stops a plant that hangs in it once the
        bag is closed, and counts the run)."""
        self.timing.close()
        self.cmd_log.close()
        self.gc_log.close()
        if self._beat_state == 'ended' and self.exit_code == 0:   # a failed run is never 'closed'
            self._beat(self._beat_k, force=True, state='closed')

    def _linger(self, executor, k):
        """Keep the latched run status alive until the recorder has it (or briefly)."""
        t0 = time.monotonic()
        limit = 10.0 if 'recorder' in self.wait_for else 0.5
        while time.monotonic() - t0 < limit and not self.recorder_finished and not (
                ri.stop_requested() and time.monotonic() - t0 > 2.0):
            executor.spin_once(timeout_sec=0.05)
            self._beat(k, state='ended')


def main(args=None):
    raise SystemExit(ri.run_node(PlantNode, 'plant', args))


if __name__ == '__main__':
    main()

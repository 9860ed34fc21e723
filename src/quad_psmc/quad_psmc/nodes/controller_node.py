"""Controller node: ``-p mode:=dsmc|nmpc|psmc``; one control law per step, whichever mode is set.

Inputs: /quad/pose + /quad/twist (the state at t_k; with ``state_source:=estimate`` the
estimator's /quad/odom instead, docs/realism.md) and /quad/reference/preview (the reference
from t_k on), taken as bytes (ros/wire.py). Output, stamped t_k: /quad/cmd first (the plant waits
for it), then /quad/controller/attitude_ref and /quad/controller/status: every step, a full status
(compute time, solver status, fallbacks...) when anything but the compute time, iterations and
mode changed or every ``status.full_every`` steps, else a compact one with only those three
(message 'unchanged'; the analyser fills in the rest). ``mode`` may be changed at run time
(``ros2 param set``); invalid values are rejected with the reason.
A non-finite state or reference never yields a non-finite command: the node holds a hover
command within the input bounds and reports it.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray

from quad_psmc.ros import interface as ri
from quad_psmc.ros import wire
from quad_psmc.ros.timing_log import GcLog, TimingLog
from quad_psmc.io.config import ConfigError, GAIN_SETS, gain_set, rescue_dsmc_gains
from quad_psmc.controllers import MODES, ModeUnavailable, check_mode, controller_class, rescue_law
from quad_psmc.core.step import PER_STEP_KEYS, STATUS_KEYS, status_values, ControlStep, DomainLimits


__all__ = ['STATUS_KEYS', 'ControllerNode', 'main']


class ControllerNode(ri.FinishingNode):
    def __init__(self):
        super().__init__('controller')
        d = ri.describe
        self.declare_parameter('mode', 'dsmc', d(f"control law: {' | '.join(MODES)} (settable at run time)"))
        self.declare_parameter('gain_set', 'tuned', d(f"gains: {' | '.join(GAIN_SETS)} or a .yaml path",
                                                      read_only=True))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('exit_on_finish', False, d('exit when the run has ended and the recorder has closed '
                                                          'its bag (no recorder: on the run status)'))
        self.declare_parameter('state_source', 'truth', d("the state the law reads: 'truth' (/quad/pose, /quad/twist) "
                                                          "or 'estimate' (/quad/odom)", read_only=True))
        self.declare_parameter('fault_injection.nan_command_at', -1.0,
                               d('test hook: publish a NaN command at this sim time (s), bypassing every guard; '
                                 '-1: off', -1.0, 86400.0))
        self.declare_parameter('status.full_every', 100,
                               d('steps between full /quad/controller/status messages when nothing changes '
                                 '(1: every step full)', 1, 100000, integer=True, read_only=True))
        self.declare_parameter('rescue.max_tilt', DomainLimits.max_tilt_rad,
                               d('an MPC law is handed only states with |phi|, |theta| below this (rad); beyond it '
                                 'a saturated DSMC (hand set) flies, counted as a rescue', 0.1, 3.2, read_only=True))
        self.declare_parameter('rescue.max_rate', DomainLimits.max_rate_rad_s,
                               d('... and body rates below this (rad/s)', 1.0, 1000.0, read_only=True))
        self.params = ri.declare_model_parameters(self)
        self.sched_priority = ri.declare_sched_priority(self)
        self.dt = float(self.get_parameter('dt').value)
        gs = self.get_parameter('gain_set').value
        self.gain_keys, self.fixed_gains = {}, {}
        for mode in MODES:
            gains = gain_set(gs, mode)
            # a mapping (the MPC's fallback DSMC gains) or an unset value (None: the law's derived
            # default, e.g. prediction_step = dt) is no ROS parameter: it is passed as it is
            self.fixed_gains[mode] = {k: v for k, v in gains.items() if isinstance(v, dict) or v is None}
            self.gain_keys[mode] = [k for k in gains if k not in self.fixed_gains[mode]]
            for key in self.gain_keys[mode]:
                self.declare_parameter(f'{mode}.{key}', gains[key], d(f'{mode} gain {key} (gain set {gs})'))
        mode = self.get_parameter('mode').value
        check_mode(mode)
        self.nan_command_at = float(self.get_parameter('fault_injection.nan_command_at').value)

        # the endpoints first: DDS discovery runs (in its own threads) while the law is built below
        q = ri.STEP_QOS
        self.pub_cmd = self.create_publisher(WrenchStamped, ri.CMD, q)
        self.pub_att = self.create_publisher(Vector3Stamped, ri.ATT_REF, q)
        self.pub_status = self.create_publisher(ri.DiagnosticArray, ri.CTRL_STATUS, q)
        self.status = wire.StatusThrottle(int(self.get_parameter('status.full_every').value),
                                          per_step=PER_STEP_KEYS)
        self.poses, self.twists, self.previews = {}, {}, {}
        source = self.get_parameter('state_source').value
        if source == 'truth':
            state = [self.create_subscription(PoseStamped, ri.POSE, self._on_pose, q, raw=True),
                     self.create_subscription(TwistStamped, ri.TWIST, self._on_twist, q, raw=True)]
        elif source == 'estimate':
            state = [self.create_subscription(Odometry, ri.ODOM, self._on_odom, q, raw=True)]
        else:
            raise ValueError(f"'state_source' must be truth or estimate, got '{source}'")
        self.subs = state + [self.create_subscription(Float64MultiArray, ri.PREVIEW, self._on_preview, q, raw=True)]
        self.run_end = ri.RunEnd(self)
        self.controllers = {}
        self.ctrl = self._build(mode)    # an MPC law loads or compiles its solver here
        self.mode = mode
        self.add_on_set_parameters_callback(self._on_set)
        limits = DomainLimits(float(self.get_parameter('rescue.max_tilt').value),
                              float(self.get_parameter('rescue.max_rate').value))
        rescue = rescue_law(self.params, self.dt, rescue_dsmc_gains())
        self.step = ControlStep(self.ctrl, self.params.hover_thrust, self.dt, rescue, limits)
        self.ready = ri.ReadyWhenMatched(self, 'controller', self.subs, lambda: {'mode': self.mode})
        # QUAD_PSMC_TIMING_DIR: per step, when each input arrived, the law ran and the command left
        self.timing = TimingLog('controller', ('stamp_ns', 'pose_rx', 'twist_rx', 'preview_rx', 'start', 'computed',
                                               'published', 'iterations'))
        self.rx: dict[int, list] = {}
        self.gc_log = GcLog('controller')   # off, like the timing log, without QUAD_PSMC_TIMING_DIR

    def close(self):
        """node_main calls this at exit: the timing log (if asked for) goes to disk."""
        self.timing.close()
        self.gc_log.close()

    def _arrived(self, ns, i):
        if self.timing.on:
            self.rx.setdefault(ns, [float('nan')] * 3)[i] = time.monotonic()

    # -- controllers --------------------------------------------------------------------------------
    def _gains(self, mode, overrides=None):
        g = {k: self.get_parameter(f'{mode}.{k}').value for k in self.gain_keys[mode]}
        g.update(self.fixed_gains[mode])
        g.update(overrides or {})
        return g

    def _build(self, mode, overrides=None):
        cls = controller_class(mode)
        ctrl = cls(self.params, self.dt, self._gains(mode, overrides))
        t0 = time.monotonic()
        ctrl.warmup()
        self.get_logger().info(f'{mode} ready in {time.monotonic() - t0:.2f} s')
        self.controllers[mode] = ctrl
        return ctrl

    def _on_set(self, params):
        for p in params:
            if p.name == 'mode':
                if p.type_ != Parameter.Type.STRING:
                    return SetParametersResult(successful=False, reason='mode must be a string')
                try:
                    check_mode(p.value)
                    ctrl = self.controllers.get(p.value) or self._build(p.value)
                except (ModeUnavailable, ValueError, ConfigError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                ctrl.reset()
                self.ctrl, self.mode = ctrl, p.value
                self.get_logger().info(f'mode switched to {p.value}')
            elif p.name == 'fault_injection.nan_command_at':
                self.nan_command_at = float(p.value)
            elif '.' in p.name and p.name.split('.', 1)[0] in MODES:
                mode, key = p.name.split('.', 1)
                try:
                    ctrl = self._build(mode, {key: p.value})
                except (ValueError, ConfigError, TypeError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                if mode == self.mode:
                    self.ctrl = ctrl
        return SetParametersResult(successful=True)

    # -- data -----------------------------------------------------------------------------------------
    def _on_pose(self, data):
        ns, values = wire.POSE.decode(data)
        self.poses[ns] = values
        self._arrived(ns, 0)
        self._try(ns)

    def _on_twist(self, data):
        ns, values = wire.TWIST.decode(data)
        self.twists[ns] = values
        self._arrived(ns, 1)
        self._try(ns)

    def _on_odom(self, data):
        ns, values = wire.ODOM.decode(data)     # the estimate's pose and twist (core.estimator.odom_values)
        self.poses[ns], self.twists[ns] = values[0:7], values[43:49]
        self._arrived(ns, 0)
        self._arrived(ns, 1)
        self._try(ns)

    def _on_preview(self, data):
        ref = wire.preview_from_bytes(data)
        ns = int(round(ref.t[0] * ri.NS_PER_S)) if len(ref) and np.isfinite(ref.t[0]) else -1
        self.previews[ns] = ref
        self._arrived(ns, 2)
        self._try(ns)

    def _try(self, ns):
        if ns in self.poses and ns in self.twists and ns in self.previews:
            pose, twist, ref = self.poses.pop(ns), self.twists.pop(ns), self.previews.pop(ns)
            for buf in (self.poses, self.twists, self.previews):
                if buf and min(buf) < ns:
                    for old in [s for s in buf if s < ns]:
                        del buf[old]
            self._step(ns, wire.paper_state(pose, twist), ref)

    def _step(self, ns, x, ref):
        t_start = time.monotonic() if self.timing.on else 0.0
        self.step.controller = self.ctrl
        out = self.step(x, ref)
        t_computed = time.monotonic() if self.timing.on else 0.0
        u = out.u
        if out.safe_hold and (self.step.safe_holds == 1 or self.step.safe_holds % 100 == 0):
            self.get_logger().error(f'{out.message}: holding hover command ({self.step.safe_holds} steps)')
        if 0 <= self.nan_command_at <= ns / ri.NS_PER_S:
            u = np.full(4, np.nan)
        self.pub_cmd.publish(wire.wrench(ns, u))     # first: the plant waits for it
        if self.timing.on:
            rx = self.rx.pop(ns, [float('nan')] * 3)
            for old in [s for s in self.rx if s < ns]:
                del self.rx[old]
            self.timing.add(ns, *rx, t_start, t_computed, time.monotonic(), (out.info or {}).get('iterations', ''))
        self.pub_att.publish(wire.vector3(ns, out.attitude_ref))
        values = {'mode': self.mode, 'compute_time_ms': out.compute_s * 1e3, 'safe_holds': self.step.safe_holds,
                  'rescues': self.step.rescues}
        values.update(status_values(out.info))
        self.pub_status.publish(self.status.encode(ns, 'controller', out.level, out.message or self.mode, values))


def main(args=None):
    raise SystemExit(ri.run_node(ControllerNode, 'controller', args))


if __name__ == '__main__':
    main()

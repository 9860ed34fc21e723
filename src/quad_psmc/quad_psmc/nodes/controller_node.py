"""Controller node: ``-p mode:=dsmc|nmpc|psmc``; one control law per step, whichever mode is set.

Inputs: /quad/pose + /quad/twist (the state at t_k) and /quad/reference/preview (the reference
from t_k on). Output, stamped t_k: /quad/cmd, /quad/controller/attitude_ref and a per-step
/quad/controller/status (compute time, solver status, fallbacks). ``mode`` may be changed at
run time (``ros2 param set``); invalid values are rejected with the reason.
A non-finite state or reference never yields a non-finite command: the node holds a hover
command within the input bounds and reports it.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from std_msgs.msg import Float64MultiArray

from quad_psmc.ros import interface as ri
from quad_psmc.io.config import ConfigError, GAIN_SETS, config_dir, gain_set, load_params_file, quad_params
from quad_psmc.controllers import MODES, ModeUnavailable, check_mode, controller_class
from quad_psmc.core.reference import resample


class ControllerNode(Node):
    def __init__(self):
        super().__init__('controller')
        d = ri.describe
        self.declare_parameter('mode', 'dsmc', d(f"control law: {' | '.join(MODES)} (settable at run time)"))
        self.declare_parameter('gain_set', 'tuned', d(f"gains: {' | '.join(GAIN_SETS)} or a .yaml path",
                                                      read_only=True))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('exit_on_finish', False, d('exit when the plant reports the run finished'))
        self.declare_parameter('fault_injection.nan_command_at', -1.0,
                               d('test hook: publish a NaN command at this sim time (s), bypassing every guard; '
                                 '-1: off', -1.0, 86400.0))
        defaults = load_params_file(config_dir() / 'quadrotor.yaml')
        for key, value in defaults.items():
            self.declare_parameter(key, float(value), d(f'model parameter {key} (SI)', read_only=True))
        self.params = quad_params({k: self.get_parameter(k).value for k in defaults})
        self.dt = float(self.get_parameter('dt').value)
        gs = self.get_parameter('gain_set').value
        self.gain_keys = {}
        for mode in MODES:
            gains = gain_set(gs, mode)
            self.gain_keys[mode] = list(gains)
            for key, value in gains.items():
                self.declare_parameter(f'{mode}.{key}', value, d(f'{mode} gain {key} (gain set {gs})'))
        mode = self.get_parameter('mode').value
        check_mode(mode)
        self.controllers = {}
        self.ctrl = self._build(mode)
        self.mode = mode
        self.add_on_set_parameters_callback(self._on_set)

        q = ri.STEP_QOS
        self.pub_cmd = self.create_publisher(WrenchStamped, ri.CMD, q)
        self.pub_att = self.create_publisher(Vector3Stamped, ri.ATT_REF, q)
        self.pub_status = self.create_publisher(ri.DiagnosticArray, ri.CTRL_STATUS, q)
        self.poses, self.twists, self.previews = {}, {}, {}
        self.subs = [self.create_subscription(PoseStamped, ri.POSE, self._on_pose, q),
                     self.create_subscription(TwistStamped, ri.TWIST, self._on_twist, q),
                     self.create_subscription(Float64MultiArray, ri.PREVIEW, self._on_preview, q)]
        self.create_subscription(ri.DiagnosticArray, ri.RUN_STATUS, self._on_run_status, ri.LATCHED_QOS)
        self.safe_holds = 0
        self.rescues = 0
        self.rescue = controller_class('dsmc')(self.params, self.dt, dict(gain_set('tuned', 'dsmc'), saturate=True))
        self.done = False
        self._ready_pub = None
        self.timer = self.create_timer(0.02, self._check_ready)

    # -- controllers --------------------------------------------------------------------------------
    def _gains(self, mode, overrides=None):
        g = {k: self.get_parameter(f'{mode}.{k}').value for k in self.gain_keys[mode]}
        g.update(overrides or {})
        return g

    def _build(self, mode, overrides=None):
        cls = controller_class(mode)
        ctrl = cls(self.params, self.dt, self._gains(mode, overrides))
        if hasattr(ctrl, 'warmup'):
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
    def _check_ready(self):
        if all(s.get_publisher_count() > 0 for s in self.subs):
            self._ready_pub = ri.announce_ready(self, 'controller', mode=self.mode)
            self.timer.cancel()

    def _on_run_status(self, m):
        if self.get_parameter('exit_on_finish').value:
            self.done = True

    def _on_pose(self, m):
        ns = ri.stamp_ns(m.header.stamp)
        self.poses[ns] = m
        self._try(ns)

    def _on_twist(self, m):
        ns = ri.stamp_ns(m.header.stamp)
        self.twists[ns] = m
        self._try(ns)

    def _on_preview(self, m):
        ref = ri.preview_from_msg(m)
        ns = int(round(ref.t[0] * ri.NS_PER_S)) if len(ref) and np.isfinite(ref.t[0]) else -1
        self.previews[ns] = ref
        self._try(ns)

    def _try(self, ns):
        if ns in self.poses and ns in self.twists and ns in self.previews:
            pose, twist, ref = self.poses.pop(ns), self.twists.pop(ns), self.previews.pop(ns)
            for buf in (self.poses, self.twists, self.previews):
                for old in [s for s in buf if s < ns]:
                    del buf[old]
            self._step(ns, ri.state_from_msgs(pose, twist), ref)

    def _step(self, ns, x, ref):
        ctrl = self.ctrl
        t0 = time.perf_counter()
        level, message, info = ri.DIAG_OK, self.mode, {}
        if not (np.all(np.isfinite(x)) and ref.is_finite()):
            u, att, level, message = self._safe(x), np.zeros(3), ri.DIAG_ERROR, 'non-finite state or reference'
        elif hasattr(ctrl, 'warmup') and not self._in_ocp_domain(x):
            # an optimiser is never handed a tumbling vehicle (|phi| or |theta| beyond its bounds,
            # body rates beyond 30 rad/s): fatrop was seen not to return on such states
            out = self.rescue.compute(x, resample(ref, 1, self.dt))
            self.rescues += 1
            u, att, level, message = out.u, out.attitude_ref, ri.DIAG_WARN, 'state outside the OCP domain: DSMC'
            info = {'fallback': 'dsmc'}
        else:
            step = getattr(ctrl, 'preview_step', self.dt)
            ref = resample(ref, ctrl.horizon + 1, step)
            out = ctrl.compute(x, ref)
            u, att, info = out.u, out.attitude_ref, out.info
            if not (np.all(np.isfinite(u)) and np.all(np.isfinite(att))):
                u, att, level, message = self._safe(x), np.zeros(3), ri.DIAG_ERROR, 'controller output non-finite'
        dt_ms = (time.perf_counter() - t0) * 1e3
        inject = self.get_parameter('fault_injection.nan_command_at').value
        if 0 <= inject <= ns / ri.NS_PER_S:
            u = np.full(4, np.nan)
        self.pub_cmd.publish(ri.make_wrench(ns, u))
        self.pub_att.publish(ri.make_vector3(ns, att))
        values = {'mode': self.mode, 'compute_time_ms': dt_ms, 'safe_holds': self.safe_holds,
                  'rescues': self.rescues}
        for key in ('solver_status', 'iterations', 'fallback', 'fallbacks_total', 'terminal_band_active',
                    'saturated'):
            if key in info:
                values[key] = info[key]
        if info.get('fallback'):
            level = max(level, ri.DIAG_WARN)
        self.pub_status.publish(ri.make_diagnostics(ns, 'controller', level, message, values))

    @staticmethod
    def _in_ocp_domain(x) -> bool:
        return abs(x[6]) < 1.5 and abs(x[8]) < 1.5 and max(abs(x[7]), abs(x[9]), abs(x[11])) < 30.0

    def _safe(self, x):
        """A hover-like command within the input bounds, for inputs that cannot be trusted."""
        self.safe_holds += 1
        if self.safe_holds == 1 or self.safe_holds % 100 == 0:
            self.get_logger().error(f'non-finite input: holding hover command ({self.safe_holds} steps)')
        return np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])


def main(args=None):
    raise SystemExit(ri.run_node(ControllerNode, 'controller', args))


if __name__ == '__main__':
    main()

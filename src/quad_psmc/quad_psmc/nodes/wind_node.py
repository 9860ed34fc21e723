"""Wind disturbance node: Dryden gusts (SPEC 5) on /quad/wind, one sample per control step.

The gust sequence depends only on the seed and time, so, like the trajectory, the node
publishes ``lead_steps`` ahead of /clock (lockstep and real time alike); each sample carries the
stamp of the step it belongs to. linear = gust velocity (m/s, world ENU), angular = gust rates
(rad/s). Parameters: every field of ``quad_psmc.core.wind.dryden.DrydenParams`` as ``dryden.<field>``.
"""
from __future__ import annotations

import dataclasses

from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from quad_psmc.ros import interface as ri
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind


class WindNode(Node):
    def __init__(self):
        super().__init__('wind')
        d = ri.describe
        self.declare_parameter('duration', 0.0, d('run length (s): nothing is published past it (0: unbounded)',
                                                  0.0, 86400.0, read_only=True))
        self.declare_parameter('lead_steps', 50, d('steps published ahead of /clock', 1, 400, integer=True,
                                                   read_only=True))
        self.declare_parameter('exit_on_finish', False, d('exit when the plant reports the run finished'))
        self.declare_parameter('fault_injection.nan_wind_at', -1.0,
                               d('test hook: NaN gusts from this sim time (s); -1: off', -1.0, 86400.0,
                                 read_only=True))
        for f in dataclasses.fields(DrydenParams):
            default = f.default
            if f.name == 'w20':
                default = 'light'
            self.declare_parameter(f'dryden.{f.name}', default, ParameterDescriptor(
                description=f'Dryden model: {f.name} (see docs/wind.md)', read_only=True, dynamic_typing=True))
        values = {f.name: self.get_parameter(f'dryden.{f.name}').value for f in dataclasses.fields(DrydenParams)}
        self.model = DrydenWind(DrydenParams.from_dict(values))
        self.dt_ns = int(round(self.model.params.dt * ri.NS_PER_S))
        self.lead = int(self.get_parameter('lead_steps').value)
        self.nan_at = float(self.get_parameter('fault_injection.nan_wind_at').value)
        n = int(round(self.get_parameter('duration').value * ri.NS_PER_S)) // self.dt_ns
        self.last_k = n - 1 if n > 0 else None
        self.pub = self.create_publisher(TwistStamped, ri.WIND, ri.STEP_QOS)
        self.sub_clock = self.create_subscription(Clock, ri.CLOCK, self._on_clock, ri.STEP_QOS)
        self.create_subscription(ri.DiagnosticArray, ri.RUN_STATUS, self._on_run_status, ri.LATCHED_QOS)
        self.next_k = 0
        self.done = False
        self._publish_until(self.lead)
        self._ready_pub = None
        self.timer = self.create_timer(0.02, self._check_ready)

    def _check_ready(self):
        if self.sub_clock.get_publisher_count() > 0:
            self._ready_pub = ri.announce_ready(self, 'wind', seed=self.model.params.seed)
            self.timer.cancel()

    def _on_run_status(self, m):
        if self.get_parameter('exit_on_finish').value:
            self.done = True

    def _publish_until(self, k_last):
        if self.last_k is not None:
            k_last = min(k_last, self.last_k)
        while self.next_k <= k_last:
            g = self.model.step()
            if 0 <= self.nan_at <= self.next_k * self.dt_ns / ri.NS_PER_S:
                g = g * float('nan')
            self.pub.publish(ri.make_twist(self.next_k * self.dt_ns, g[:3], g[3:]))
            self.next_k += 1

    def _on_clock(self, m):
        k = ri.stamp_ns(m.clock) // self.dt_ns
        if self.next_k <= k + self.lead // 2:
            self._publish_until(k + self.lead)


def main(args=None):
    raise SystemExit(ri.run_node(WindNode, 'wind', args))


if __name__ == '__main__':
    main()

"""Wind disturbance node: Dryden gusts (SPEC 5) on /quad/wind, one sample per control step.

The gust sequence depends only on the seed and time, so, like the trajectory, the node
publishes ``lead_steps`` ahead of /clock (lockstep and real time alike); each sample carries the
stamp of the step it belongs to. linear = gust velocity (m/s, world ENU), angular = gust rates
(rad/s). Parameters: every field of ``quad_psmc.core.wind.dryden.DrydenParams`` as ``dryden.<field>``; or
``from_bag:=PATH``: the gusts recorded in an earlier bag (its /quad/wind, bit for bit, on the
steps of ``dryden.dt``; calm past its end), so that another controller flies the same history.
"""
from __future__ import annotations

import dataclasses

from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from quad_psmc.ros import interface as ri
from quad_psmc.io.bag_reader import BagError, read_run
from quad_psmc.core.disturbances import RecordedWind
from quad_psmc.ros import wire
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
        self.declare_parameter('from_bag', '', d('replay the /quad/wind of this bag instead of the Dryden model',
                                                  read_only=True))
        values = {f.name: self.get_parameter(f'dryden.{f.name}').value for f in dataclasses.fields(DrydenParams)}
        params = DrydenParams.from_dict(values)
        self.model = self._recorded(params.dt) if self.get_parameter('from_bag').value else DrydenWind(params)
        self.seed = params.seed if isinstance(self.model, DrydenWind) else None
        self.dt_ns = int(round(params.dt * ri.NS_PER_S))
        self.lead = int(self.get_parameter('lead_steps').value)
        self.nan_at = float(self.get_parameter('fault_injection.nan_wind_at').value)
        n = int(round(self.get_parameter('duration').value * ri.NS_PER_S)) // self.dt_ns
        self.last_k = n - 1 if n > 0 else None
        self.pub = self.create_publisher(TwistStamped, ri.WIND, ri.STEP_QOS)
        self.sub_clock = self.create_subscription(Clock, ri.CLOCK, self._on_clock, ri.STEP_QOS, raw=True)
        self.create_subscription(ri.DiagnosticArray, ri.RUN_STATUS, self._on_run_status, ri.LATCHED_QOS, raw=True)
        self.next_k = 0
        self.done = False
        self._publish_until(self.lead)
        self._ready_pub = None
        self.timer = self.create_timer(0.02, self._check_ready)

    def _check_ready(self):
        if self.sub_clock.get_publisher_count() > 0:
            self._ready_pub = ri.announce_ready(self, 'wind', seed=self.seed)
            self.timer.cancel()

    def _recorded(self, dt: float) -> RecordedWind:
        src = self.get_parameter('from_bag').value
        try:
            data = read_run(src, topics=[ri.WIND])
        except BagError as exc:
            raise ValueError(f"'from_bag': {exc}") from None
        if not data.has(ri.WIND):
            raise ValueError(f"'from_bag': {src} has no {ri.WIND} messages")
        s = data.series[ri.WIND]
        self.get_logger().info(f'replaying {len(s.t_ns)} gust samples of {src}')
        return RecordedWind(s.t_ns, s.values, dt, src)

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
            self.pub.publish(wire.twist(self.next_k * self.dt_ns, g[:3], g[3:]))
            self.next_k += 1

    def _on_clock(self, data):
        k = wire.stamp_ns(data) // self.dt_ns
        if self.next_k <= k + self.lead // 2:
            self._publish_until(k + self.lead)


def main(args=None):
    raise SystemExit(ri.run_node(WindNode, 'wind', args))


if __name__ == '__main__':
    main()

"""Wind disturbance node: Dryden gusts (docs/model.md §5) on /quad/wind, one sample per control step.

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

from quad_psmc.ros import interface as ri
from quad_psmc.io.bag_reader import BagError, read_run
from quad_psmc.core.disturbances import RecordedWind
from quad_psmc.ros import wire
from quad_psmc.ros.lookahead import LookAheadNode
from quad_psmc.core.wind.dryden import DrydenParams, DrydenWind


class WindNode(LookAheadNode):
    def __init__(self):
        super().__init__('wind')
        d = ri.describe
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
        self.nan_at = float(self.get_parameter('fault_injection.nan_wind_at').value)
        self.pub = self.create_publisher(TwistStamped, ri.WIND, ri.STEP_QOS)
        self.start(params.dt, 'wind', lambda: {'seed': self.seed})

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

    def publish_steps(self, steps):
        for k in steps:
            g = self.model.step()
            if 0 <= self.nan_at <= k * self.dt_ns / ri.NS_PER_S:
                g = g * float('nan')
            self.pub.publish(wire.twist(k * self.dt_ns, g[:3], g[3:]))


def main(args=None):
    raise SystemExit(ri.run_node(WindNode, 'wind', args))


if __name__ == '__main__':
    main()

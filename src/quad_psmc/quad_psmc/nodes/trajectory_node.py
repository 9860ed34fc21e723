"""Trajectory generator node: /quad/reference/pose and the horizon preview for each step.

The reference is a known function of time, so the node publishes ``lead_steps`` ahead of the
plant's /clock: it is never on the lockstep's critical path. Messages carry the stamp of the
step they are the reference for.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray

from quad_psmc.ros import interface as ri
from quad_psmc.core.trajectories import TRAJECTORIES, make_trajectory, trajectory_params


def _kind_defaults(kind):
    """ROS parameter defaults (floats or float lists) of a trajectory kind's shape parameters."""
    return {name: [float(a) for a in v] if isinstance(v, (tuple, list)) else float(v)
            for name, v in trajectory_params(kind).items()}


class TrajectoryNode(Node):
    def __init__(self):
        super().__init__('trajectory')
        d = ri.describe
        self.declare_parameter('kind', 'hover', d(f"trajectory: {', '.join(sorted(TRAJECTORIES))}", read_only=True))
        self.declare_parameter('origin', [0.0, 0.0, 0.0], d('start point (m, world)', read_only=True))
        self.declare_parameter('yaw', 0.0, d('reference yaw (rad)', -3.15, 3.15, read_only=True))
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('preview.points', 16, d('samples in the preview, row 0 = current step', 1, 500,
                                                       integer=True, read_only=True))
        self.declare_parameter('preview.step', 0.01, d('time between preview samples (s)', 1e-3, 1.0, read_only=True))
        self.declare_parameter('duration', 0.0, d('run length (s): nothing is published past it (0: unbounded)',
                                                  0.0, 86400.0, read_only=True))
        self.declare_parameter('lead_steps', 50, d('steps published ahead of /clock', 1, 400, integer=True,
                                                   read_only=True))
        self.declare_parameter('fault_injection.nan_reference_at', -1.0,
                               d('test hook: NaN references from this sim time (s); -1: off', -1.0, 86400.0,
                                 read_only=True))
        for kind in TRAJECTORIES:
            for name, default in _kind_defaults(kind).items():
                self.declare_parameter(f'{kind}.{name}', default, d(f'{kind} trajectory: {name}', read_only=True))
        g = self.get_parameter
        kind = g('kind').value
        if kind not in TRAJECTORIES:
            raise ValueError(f"unknown trajectory kind '{kind}'; valid: {', '.join(sorted(TRAJECTORIES))}")
        kw = {name: g(f'{kind}.{name}').value for name in _kind_defaults(kind)}
        self.traj = make_trajectory(kind, origin=g('origin').value, yaw=g('yaw').value, **kw)
        self.dt_ns = int(round(g('dt').value * ri.NS_PER_S))
        self.n_preview = int(g('preview.points').value)
        self.preview_step = float(g('preview.step').value)
        self.lead = int(g('lead_steps').value)
        self.nan_at = float(g('fault_injection.nan_reference_at').value)
        n = int(round(g('duration').value * ri.NS_PER_S)) // self.dt_ns
        self.last_k = n - 1 if n > 0 else None
        self.pub_ref = self.create_publisher(PoseStamped, ri.REF_POSE, ri.STEP_QOS)
        self.pub_preview = self.create_publisher(Float64MultiArray, ri.PREVIEW, ri.STEP_QOS)
        self.sub_clock = self.create_subscription(Clock, ri.CLOCK, self._on_clock, ri.STEP_QOS)
        self.next_k = 0
        self._publish_until(self.lead)
        self._ready_pub = None
        self.timer = self.create_timer(0.02, self._check_ready)

    def _check_ready(self):
        if self.sub_clock.get_publisher_count() > 0:
            self._ready_pub = ri.announce_ready(self, 'trajectory')
            self.timer.cancel()

    def _publish_until(self, k_last):
        if self.last_k is not None:
            k_last = min(k_last, self.last_k)
        while self.next_k <= k_last:
            k = self.next_k
            ns = k * self.dt_ns
            ref = self.traj.preview(ns / ri.NS_PER_S, self.n_preview, self.preview_step)
            if 0 <= self.nan_at <= ns / ri.NS_PER_S:
                ref.pos[:] = np.nan
            self.pub_ref.publish(ri.make_pose(ns, ref.pos[0], (0.0, 0.0, ref.yaw[0])))
            self.pub_preview.publish(ri.make_preview(ref))
            self.next_k += 1

    def _on_clock(self, m):
        k = ri.stamp_ns(m.clock) // self.dt_ns
        if self.next_k <= k + self.lead // 2:  # top up in batches: fewer wake-ups, same messages
            self._publish_until(k + self.lead)


def main(args=None):
    raise SystemExit(ri.run_node(TrajectoryNode, 'trajectory', args))


if __name__ == '__main__':
    main()

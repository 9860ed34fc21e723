"""Trajectory generator node: /quad/reference/pose and the horizon preview for each step.

The reference is a known function of time, so the node publishes ``lead_steps`` ahead of the
plant's /clock: it is never on the lockstep's critical path. Messages carry the stamp of the
step they are the reference for.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray

from quad_psmc.ros import interface as ri
from quad_psmc.ros import wire
from quad_psmc.ros.lookahead import LookAheadNode
from quad_psmc.core.trajectories import TRAJECTORIES, make_trajectory, trajectory_params


def _kind_defaults(kind):
    """ROS parameter defaults (floats or float lists) of a trajectory kind's shape parameters."""
    return {name: [float(a) for a in v] if isinstance(v, (tuple, list)) else float(v)
            for name, v in trajectory_params(kind).items()}


class TrajectoryNode(LookAheadNode):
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
        self.declare_parameter('fault_injection.nan_reference_at', -1.0,
                               d('test hook: NaN references from this sim time (s); -1: off', -1.0, 86400.0,
                                 read_only=True))
        for kind in TRAJECTORIES:
            for name, default in _kind_defaults(kind).items():
                self.declare_parameter(f'{kind}.{name}', default, d(f'{kind} trajectory: {name}', read_only=True))
        param = self.get_parameter
        kind = param('kind').value
        if kind not in TRAJECTORIES:
            raise ValueError(f"unknown trajectory kind '{kind}'; valid: {', '.join(sorted(TRAJECTORIES))}")
        kw = {name: param(f'{kind}.{name}').value for name in _kind_defaults(kind)}
        self.traj = make_trajectory(kind, origin=param('origin').value, yaw=param('yaw').value, **kw)
        self.n_preview = int(param('preview.points').value)
        self.preview_step = float(param('preview.step').value)
        self.nan_at = float(param('fault_injection.nan_reference_at').value)
        self.pub_ref = self.create_publisher(PoseStamped, ri.REF_POSE, ri.STEP_QOS)
        self.pub_preview = self.create_publisher(Float64MultiArray, ri.PREVIEW, ri.STEP_QOS)
        self.preview_codec = wire.PreviewCodec(self.n_preview)
        self.start(param('dt').value, 'trajectory')

    def publish_steps(self, steps):
        # one vectorised evaluation for the whole batch (the same values as one call per step)
        refs = self.traj.previews([k * self.dt_ns / ri.NS_PER_S for k in steps], self.n_preview, self.preview_step)
        for k, ref in zip(steps, refs):
            ns = k * self.dt_ns
            if 0 <= self.nan_at <= ns / ri.NS_PER_S:
                ref.pos[:] = np.nan
            self.pub_ref.publish(wire.pose(ns, ref.pos[0], (0.0, 0.0, ref.yaw[0])))
            self.pub_preview.publish(self.preview_codec.encode(ref))


def main(args=None):
    raise SystemExit(ri.run_node(TrajectoryNode, 'trajectory', args))


if __name__ == '__main__':
    main()

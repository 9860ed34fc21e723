"""Estimator node: the EKF of docs/realism.md (``core.estimator.Ekf``) between the sensors and the controller.

Inputs, taken as bytes (ros/wire.py): /quad/sensors/pose and /quad/sensors/twist of step k, and
/quad/cmd of step k - 1 (the command the filter's prediction needs). Output: /quad/odom stamped
t_k (nav_msgs/Odometry: the estimate, the pose and twist blocks of its covariance), which the
controller reads with ``state_source:=estimate``. The steps are taken strictly in order, so the
graph computes exactly what the in-process loop computes. Parameters: Table 1 (``quad.*``), ``dt``,
``substeps`` (the plant's), the profile's ``actuators.*`` and ``sensors.*`` (the filter knows its
motors and its sensors' noise) and ``estimator.*`` (process noise). A diverging estimate stops the
node with a one-line reason and exit code 1 (run_scenario.sh then stops the run and names it).
"""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry

from quad_psmc.core.estimator import EstimatorDiverged
from quad_psmc.core.sensors import Measurement
from quad_psmc.ros import interface as ri
from quad_psmc.ros import wire
from quad_psmc.ros.realism_params import declare_realism_parameters


class EstimatorNode(ri.FinishingNode):
    def __init__(self):
        super().__init__('estimator')
        d = ri.describe
        self.declare_parameter('dt', 0.01, d('control period (s)', 1e-3, 0.1, read_only=True))
        self.declare_parameter('substeps', 5, d("RK4 substeps of the prediction (the plant's)", 1, 1000,
                                                integer=True, read_only=True))
        self.declare_parameter('exit_on_finish', False, d('exit when the run has ended and the recorder has closed '
                                                          'its bag (no recorder: on the run status)'))
        self.params = ri.declare_model_parameters(self)
        profile = declare_realism_parameters(self, estimator=True)
        if profile.sensors is None:
            raise ValueError("the estimator needs its sensors' parameters (sensors.enabled:=true and their noise)")
        self.dt = float(self.get_parameter('dt').value)
        self.dt_ns = int(round(self.dt * ri.NS_PER_S))
        self.ekf = profile.make_estimator(self.params, self.dt, int(self.get_parameter('substeps').value))
        self.latency = int(profile.sensors.latency_steps)
        q = ri.STEP_QOS
        self.pub = self.create_publisher(Odometry, ri.ODOM, q)
        self.poses, self.twists, self.cmds = {}, {}, {}
        self.subs = [self.create_subscription(PoseStamped, ri.SENSOR_POSE, self._on_pose, q, raw=True),
                     self.create_subscription(TwistStamped, ri.SENSOR_TWIST, self._on_twist, q, raw=True),
                     self.create_subscription(WrenchStamped, ri.CMD, self._on_cmd, q, raw=True)]
        self.run_end = ri.RunEnd(self)
        self.k = 0
        self.failure: str | None = None
        self.ready = ri.ReadyWhenMatched(self, 'estimator', self.subs)

    def _on_pose(self, data):
        ns, values = wire.POSE.decode(data)
        self.poses[ns] = values
        self._advance()

    def _on_twist(self, data):
        ns, values = wire.TWIST.decode(data)
        self.twists[ns] = values
        self._advance()

    def _on_cmd(self, data):
        ns, u = wire.wrench_u(data)
        self.cmds[ns] = u
        self._advance()

    def _advance(self):
        """Every step whose inputs are all in, in order: the command of the step before (the
        prediction), then the measurement of this one (the update)."""
        while self.failure is None:
            ns = self.k * self.dt_ns
            prev = ns - self.dt_ns
            if ns not in self.poses or ns not in self.twists or (self.k > 0 and prev not in self.cmds):
                return
            if self.k > 0:
                self.ekf.command(self.cmds.pop(prev))
            m = Measurement(self.poses.pop(ns), self.twists.pop(ns), max(0, self.k - self.latency))
            try:
                est = self.ekf.step(m)
            except EstimatorDiverged as exc:
                self.failure = str(exc)
                return
            self.pub.publish(wire.ODOM.encode(ns, est.odom()))
            self.k += 1

    def run(self, executor):
        while not self.done and not ri.stop_requested() and self.failure is None:
            executor.spin_once(timeout_sec=0.1)
        if self.failure is not None:
            raise ri.FatalNodeError(self.failure)


def main(args=None):
    raise SystemExit(ri.run_node(EstimatorNode, 'estimator', args))


if __name__ == '__main__':
    main()

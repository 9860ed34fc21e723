"""The base of the nodes whose output is a known function of time (trajectory, wind): they
publish ``lead_steps`` ahead of the plant's /clock, so they are never on the lockstep's critical
path, stop at the run's last step, and announce themselves once /clock is matched."""
from __future__ import annotations

from quad_psmc.ros.node_main import FinishingNode
from rosgraph_msgs.msg import Clock

from quad_psmc.io.topics import CLOCK
from quad_psmc.ros import wire
from quad_psmc.ros.graph import ReadyWhenMatched, RunEnd, describe
from quad_psmc.ros.messages import NS_PER_S
from quad_psmc.ros.qos import STEP_QOS


class LookAheadNode(FinishingNode):
    """Subclasses call ``start(dt, role, extra)`` at the end of their ``__init__`` and implement
    ``publish_steps(steps)``: publish the messages of steps ``steps`` (a range), in order."""

    def __init__(self, name: str):
        super().__init__(name)
        self.declare_parameter('duration', 0.0, describe('run length (s): nothing is published past it '
                                                         '(0: unbounded)', 0.0, 86400.0, read_only=True))
        self.declare_parameter('lead_steps', 50, describe('steps published ahead of /clock', 1, 400, integer=True,
                                                          read_only=True))
        self.declare_parameter('top_up_steps', 0, describe(
            'publish again once the lead has shrunk by this many steps (0: half the lead; a real-time '
            'run uses 1: a steady two messages a step instead of bursts that queue ahead of a pose)',
            0, 400, integer=True, read_only=True))
        self.declare_parameter('exit_on_finish', False, describe(
            'exit when the run has ended and the recorder has closed its bag (no recorder: on the run status)'))

    def start(self, dt: float, role: str, extra=dict) -> None:
        self.dt_ns = int(round(dt * NS_PER_S))
        self.lead = int(self.get_parameter('lead_steps').value)
        top_up = int(self.get_parameter('top_up_steps').value) or self.lead // 2
        self.refill_at = max(self.lead - min(top_up, self.lead), 0)   # publish when fewer than lead - top_up ahead
        n = int(round(self.get_parameter('duration').value * NS_PER_S)) // self.dt_ns
        self.last_k = n - 1 if n > 0 else None
        self.next_k = 0
        self.sub_clock = self.create_subscription(Clock, CLOCK, self._on_clock, STEP_QOS, raw=True)
        self.run_end = RunEnd(self)
        self.publish_until(self.lead)
        self.ready = ReadyWhenMatched(self, role, [self.sub_clock], extra)

    def publish_steps(self, steps: range) -> None:
        raise NotImplementedError

    def publish_until(self, k_last: int) -> None:
        if self.last_k is not None:
            k_last = min(k_last, self.last_k)
        if self.next_k <= k_last:
            self.publish_steps(range(self.next_k, k_last + 1))
            self.next_k = k_last + 1

    def _on_clock(self, data):
        k = wire.stamp_ns(data) // self.dt_ns
        if self.next_k <= k + self.refill_at:  # top up in batches: fewer wake-ups, same messages
            self.publish_until(k + self.lead)

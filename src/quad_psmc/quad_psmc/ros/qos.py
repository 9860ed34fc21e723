"""QoS profiles of the contract's topics (docs/model.md §8)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Per-step data: reliable and transient-local so that a subscriber matched a little late (DDS
#: discovery) still gets every sample; deep enough for the trajectory's look-ahead and the
#: recorder's lag window.
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=500, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Latched state (readiness, run status).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

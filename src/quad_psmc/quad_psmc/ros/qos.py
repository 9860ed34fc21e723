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


def qos_from_recorded(profiles: list[dict]) -> QoSProfile:
    """The QoS a replay offers for a topic recorded with ``profiles`` (rosbag2 version-9 dicts),
    by rosbag2's rule (``Rosbag2QoS::adapt_offer_to_recorded_offers``): the recorded profile when
    every publisher offered the same compatibility policies, else the default (reliable,
    volatile, depth 10). Unlike rosbag2, a recorded history and depth are kept when known (rmw
    reports them 'unknown': then keep_last 10, as rosbag2 always does)."""
    if not profiles:
        return QoSProfile(depth=10)
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    if any(tuple(str(p.get(k)) for k in keys) != tuple(str(profiles[0].get(k)) for k in keys) for p in profiles):
        return QoSProfile(depth=10)
    p = profiles[0]
    rel = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT}
    dur = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL, 'volatile': DurabilityPolicy.VOLATILE}
    if p.get('history') == 'keep_all':
        q = QoSProfile(history=HistoryPolicy.KEEP_ALL)
    else:
        known = p.get('history') == 'keep_last' and int(p.get('depth') or 0) > 0
        q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(p['depth']) if known else 10)
    q.reliability = rel.get(p.get('reliability'), ReliabilityPolicy.RELIABLE)
    q.durability = dur.get(p.get('durability'), DurabilityPolicy.VOLATILE)
    return q

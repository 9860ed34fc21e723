"""Node-graph helpers every node shares: parameter descriptors and the start-up handshake on
/sil/ready (a node announces itself once its inputs are matched; no guessed sleep)."""
from __future__ import annotations

import json

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from std_msgs.msg import String

from quad_psmc.io.topics import READY
from quad_psmc.ros.qos import LATCHED_QOS


def describe(text: str, lo=None, hi=None, integer=False, read_only=False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None and hi is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


def announce_ready(node, role: str, **extra):
    """Publish (latched) that ``role`` has its inputs matched and is ready for step 0."""
    pub = node.create_publisher(String, READY, LATCHED_QOS)
    pub.publish(String(data=json.dumps({'role': role, 'node': node.get_fully_qualified_name(), **extra})))
    return pub

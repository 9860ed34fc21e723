"""Type supports loaded ahead: the C type support of every message and service type a node of
this package creates an endpoint for, loaded in this process (``load_type_supports``). rclpy
loads one when its first endpoint is created, and the first load imports rosidl's IDL parser
(lark): about a third of a node's construction. A node forked after this call (the graph
runner, cli/graph_run.py) finds them loaded. Loading creates no thread and no DDS entity, so
it is safe before a fork."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces import msg as rcl_msg, srv as rcl_srv
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String

from quad_psmc.io.topics import TOPIC_TYPES
from quad_psmc.ros.messages import message_class

#: the messages of the contract and of every node's own endpoints (rosout, parameter events)
MESSAGES = (Clock, PoseStamped, TwistStamped, WrenchStamped, Vector3Stamped, DiagnosticArray, String,
            Float64MultiArray, Time, rcl_msg.Log, rcl_msg.ParameterEvent)
#: the services every node offers (parameters, type descriptions)
SERVICES = (rcl_srv.DescribeParameters, rcl_srv.GetParameters, rcl_srv.GetParameterTypes, rcl_srv.ListParameters,
            rcl_srv.SetParameters, rcl_srv.SetParametersAtomically)


def load_type_supports() -> int:
    """Load the type supports of MESSAGES, of every topic a bag may hold (io/topics.py), and of
    SERVICES (and the type-description service's); returns how many types were loaded."""
    types = list(dict.fromkeys([*MESSAGES, *(message_class(t) for t in TOPIC_TYPES.values())])) + list(SERVICES)
    try:   # Jazzy: every node serves its types' descriptions
        from type_description_interfaces.srv import GetTypeDescription
        types.append(GetTypeDescription)
    except ImportError:   # pragma: no cover - an rclpy without the service
        pass
    for t in types:
        t.__class__.__import_type_support__()
    return len(types)

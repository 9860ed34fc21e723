"""The nodes' single import of the ROS layer: QoS (``qos``), message conversions (``messages``),
parameter descriptors and readiness (``graph``), the node main (``node_main``), and the topic
names of the contract (``quad_psmc.io.topics``). Nodes write ``ri.STEP_QOS``, ``ri.make_wrench``..."""
from quad_psmc.io.topics import *  # noqa: F401,F403
from quad_psmc.ros.graph import *  # noqa: F401,F403
from quad_psmc.ros.messages import *  # noqa: F401,F403
from quad_psmc.ros.node_main import *  # noqa: F401,F403
from quad_psmc.ros.qos import *  # noqa: F401,F403

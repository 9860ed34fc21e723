"""The node main's clean-up under the graph runner: every entity of a node destroyed through
rclpy's public calls, the node handle left to the process's end."""
import os

import pytest

rclpy = pytest.importorskip('rclpy')
from std_msgs.msg import String  # noqa: E402

from quad_psmc.ros.node_main import destroy_entities  # noqa: E402


def test_destroy_entities_leaves_no_publisher_subscription_timer_or_service():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    try:
        node = rclpy.create_node('destroy_entities_test', context=ctx)
        node.create_publisher(String, 'a', 10)
        node.create_subscription(String, 'b', lambda m: None, 10)
        node.create_timer(1.0, lambda: None)
        assert len(list(node.publishers)) == 2 and len(list(node.services)) > 0   # + parameter events, services
        destroy_entities(node)
        assert [len(list(e)) for e in (node.publishers, node.subscriptions, node.timers, node.clients,
                                       node.services, node.guards)] == [0] * 6
    finally:
        rclpy.try_shutdown(context=ctx)

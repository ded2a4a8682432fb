"""Shared fixtures of the launch-free integration tests (real rclpy, real DDS).

Each test gets a ROS_DOMAIN_ID of its own and a private rclpy Context, so tests neither see
each other's traffic nor use the default context.
"""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import next_domain_id


@pytest.fixture
def domain_id():
    return next_domain_id()


@pytest.fixture
def ros_context(domain_id, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.fixture
def executor(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()

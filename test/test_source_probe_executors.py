"""The source probe counts writers from the message info of the node's own subscription, on
both executors the nodes run on (rclpy 7.1.6's EventsExecutor passes the info in another form
than the SingleThreadedExecutor), over real DDS."""

import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from auv_depth_control.runtime import CONTROL_QOS
from auv_depth_control.sources import SOURCE_WINDOW, SourceProbe
from auv_interfaces.msg import SternPlaneCommand


@pytest.mark.parametrize('make', [EventsExecutor, SingleThreadedExecutor],
                         ids=['events', 'single'])
def test_the_probe_counts_writers_on_both_executors(ros_context, make):
    ex = make(context=ros_context)
    node = Node('probe_owner', context=ros_context)
    got, changes = [], []
    probe = SourceProbe(('delta_s_cmd',), lambda topic, n: changes.append((topic, n)))
    node.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                             probe.callback('delta_s_cmd', got.append), CONTROL_QOS)
    writers = [Node(f'writer_{k}', context=ros_context) for k in range(2)]
    pubs = [w.create_publisher(SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS) for w in writers]
    for n in (node, *writers):
        ex.add_node(n)

    def spin_until(cond, timeout, publish=()):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for k in publish:
                pubs[k].publish(SternPlaneCommand(delta_s=0.1 * (k + 1)))
            ex.spin_once(timeout_sec=0.01)
            if cond():
                return True
        return False
    try:
        assert spin_until(lambda: got and probe.live('delta_s_cmd') == 1, 10.0, publish=(0,))
        assert isinstance(got[-1], SternPlaneCommand) and got[-1].delta_s == 0.1
        assert not probe.trackers['delta_s_cmd'].unsupported
        assert probe.trackers['delta_s_cmd'].writers_seen == 1
        assert spin_until(lambda: probe.live('delta_s_cmd') == 2, 10.0, publish=(0, 1))
        assert ('delta_s_cmd', 2) in changes
        # Writer 1 goes silent: it stops counting after the window (check_expired reports it).
        t0 = time.monotonic()
        assert spin_until(lambda: probe.check_expired() or changes[-1] == ('delta_s_cmd', 1),
                          SOURCE_WINDOW + 2.0, publish=(0,))
        assert time.monotonic() - t0 >= SOURCE_WINDOW * 0.5   # not at once (load: t0 late)
        assert probe.live('delta_s_cmd') == 1
    finally:
        for n in (node, *writers):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()

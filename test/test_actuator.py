"""The plant node as the actuator driver (issue 10): with the shipped defaults it applies the
limits of a real stern plane (0.4 rad, 0.5 rad/s, 0.1 s lag, 0.5 s command timeout), refuses
non-finite commands and commands beyond the mechanical range (pi/2) and keeps the previous
one. Before the fix 1e308 and -50 rad were applied (``actuator.limit`` 0 = off) and the depth
reached 3.7e307 m.
"""

import math
import time

from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, wait_for

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode


def test_bad_commands_are_refused_and_the_limit_always_holds(ros_context, executor):
    plant = PlantSimNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    src = Node('commander', context=ros_context)
    pub = src.create_publisher(SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS)
    for n in (plant, src):
        executor.add_node(n)
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, executor)

    def send(value):
        n0 = plant.commands_received
        pub.publish(SternPlaneCommand(delta_s=value))
        assert wait_for(lambda: plant.commands_received > n0, 5.0, executor)

    send(0.1)
    assert plant.command == 0.1
    for bad in (1e308, -50.0, math.nan, math.inf, -math.inf):
        send(bad)
        assert plant.command == 0.1, bad
    assert plant.refused_commands == 5
    send(1.0)      # within the mechanical range, beyond the actuator: saturates at 0.4
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.3:   # keep commanding (no command timeout)
        send(1.0)
        executor.spin_once(timeout_sec=0.01)
    # 0.5 rad/s from 0.1: about 0.15 rad further after 0.3 s; never beyond 0.4.
    assert plant.plant.delta_s <= 0.4 + 1e-12
    assert plant.plant.delta_s < 0.1 + 0.5 * 0.35 + 1e-9
    m = plant.plant.measure()
    assert math.isfinite(m.depth) and abs(m.depth) < 1.0


def test_command_timeout_by_default(ros_context, executor):
    """No command for 0.5 s (the default actuator.command_timeout): the failsafe command."""
    plant = PlantSimNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    src = Node('commander', context=ros_context)
    pub = src.create_publisher(SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS)
    for n in (plant, src):
        executor.add_node(n)
    assert plant.command_timeout == 0.5
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, executor)
    pub.publish(SternPlaneCommand(delta_s=0.3))
    assert wait_for(lambda: plant.command == 0.3, 5.0, executor)
    t0 = time.monotonic()
    assert wait_for(lambda: plant._timed_out, 2.0, executor)
    assert 0.45 <= time.monotonic() - t0 <= 0.5 + 0.3
    assert plant.command == plant.failsafe_command

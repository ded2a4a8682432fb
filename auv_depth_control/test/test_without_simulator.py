"""A controller you can deploy alone: with ``auv_plant_sim`` made unimportable, the controller
and setpoint nodes import, start with the shipped parameters and publish over DDS.

Runs in a fresh interpreter so that nothing imported by other tests is in ``sys.modules``.
"""

import os
import subprocess
import sys
import textwrap

HERE = os.path.dirname(os.path.abspath(__file__))
YAML = os.path.join(HERE, '..', 'config', 'autopilot.yaml')   # the package's own

PROGRAM = textwrap.dedent("""
    import importlib.abc, sys, time

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == 'auv_plant_sim' or name.startswith('auv_plant_sim.'):
                raise ImportError(f'blocked: {name}')
            return None

    sys.meta_path.insert(0, Block())
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from auv_depth_control.controller_node import DepthControllerNode
    from auv_depth_control.setpoint_node import SetpointNode
    from auv_depth_control.bag import recorder, player, replay  # the bag tools too
    from auv_interfaces.msg import DepthSetpoint, SternPlaneCommand

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(sys.argv[2]))
    args = ['--ros-args', '--params-file', sys.argv[1]]
    ctrl = DepthControllerNode(context=ctx, cli_args=args + ['-p', 'watchdog.timeout:=0.05'])
    sp = SetpointNode(context=ctx, cli_args=args)
    probe = rclpy.create_node('probe', context=ctx)
    got = {'sp': 0, 'cmd': 0}
    probe.create_subscription(DepthSetpoint, 'depth_setpoint',
                              lambda m: got.__setitem__('sp', got['sp'] + 1), 10)
    probe.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                              lambda m: got.__setitem__('cmd', got['cmd'] + 1), 10)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (ctrl, sp, probe):
        ex.add_node(n)
    deadline = time.monotonic() + 20.0
    while (got['sp'] < 3 or got['cmd'] < 3) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    assert not any(m == 'auv_plant_sim' or m.startswith('auv_plant_sim.')
                   for m in sys.modules), 'auv_plant_sim got imported'
    print('setpoints', got['sp'], 'commands', got['cmd'])
    ex.shutdown()
    for n in (ctrl, sp, probe):
        n.destroy_node()
    rclpy.shutdown(context=ctx)
    sys.exit(0 if got['sp'] >= 3 and got['cmd'] >= 3 else 1)
""")


def test_controller_and_setpoint_run_without_the_simulator():
    """Blocked simulator: both nodes start, and setpoints and commands flow over DDS."""
    # The last domain of this test process's block: ROS_DOMAIN_ID is the block's first (the
    # root conftest sets it per pytest-xdist worker); a package's own tests (colcon test)
    # cannot import the root test helpers.
    domain = (int(os.environ.get('ROS_DOMAIN_ID') or 0) + 9) % 233
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run([sys.executable, '-c', PROGRAM, YAML, str(domain)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'setpoints' in r.stdout

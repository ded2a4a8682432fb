"""A parameter storm for test_reliability.py: ``python param_storm.py NODE COUNT [big]`` sends
COUNT random set_parameters requests to NODE, 4 in flight at a time (the services keep the last
10); with ``big`` one of them is a 1e6-element array. Prints 'start', then
'done <seconds> <response time of the big array>'."""

import random
import sys
import time

from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

NAMES = ['fuzzy.e_gain', 'fuzzy.e.points', 'delta_limit', 'lead.alpha', 'inner_pid.kp',
         'fuzzy.rules', 'mode', 'fuzzy.u.universe', 'watchdog.timeout', 'pitch_limit']


def _value(rng, name):
    k = rng.randrange(5)
    if k == 0:
        return [rng.uniform(-5, 5) for _ in range(rng.randrange(0, 40))]
    if k == 1:
        return rng.choice(['fuzzy', 'pid', 'x', 'NB Z PB'])
    if k == 2:
        return rng.uniform(-1, 2)
    if k == 3:
        return ['NB', 'Z', 'PB'][:rng.randrange(1, 4)]
    return rng.randrange(-3, 3)


def main():
    node_name, count = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = Node('param_storm')
    cli = node.create_client(SetParameters, f'/{node_name}/set_parameters')
    if not cli.wait_for_service(timeout_sec=20.0):
        sys.exit('no service')
    rng = random.Random(12)
    print('start', flush=True)
    t0 = time.monotonic()
    sent = 0
    big = None
    while sent < count:
        futures = []
        for _ in range(min(4, count - sent)):
            req = SetParameters.Request()
            name = rng.choice(NAMES)
            if sent == count // 2 and sys.argv[3:] == ['big']:
                p, t_big = Parameter('fuzzy.e.points', value=[0.5] * 1_000_000), time.monotonic()
                futures.append((cli.call_async(SetParameters.Request(
                    parameters=[p.to_parameter_msg()])), True, t_big))
            else:
                p = Parameter(name, value=_value(rng, name))
                req.parameters = [p.to_parameter_msg()]
                futures.append((cli.call_async(req), False, 0.0))
            sent += 1
        for f, is_big, t_big in futures:
            rclpy.spin_until_future_complete(node, f, timeout_sec=5.0)
            if is_big:
                big = time.monotonic() - t_big
    print(f'done {time.monotonic() - t0:.2f} {big}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()

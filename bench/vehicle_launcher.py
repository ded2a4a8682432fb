#!/usr/bin/env python3
"""One vehicle in one process: plant_sim, depth_controller and setpoint on one executor.

    python bench/vehicle_launcher.py --ns /auv3 [--params-file F ...] [-p NODE:NAME:=VALUE ...]

Used by bench_load.py (``--layout vehicle``). The nodes are the package's node classes,
constructed in the namespace ``--ns`` with the given parameter files and overrides, spun by
one executor made as their own ``main`` makes it (``auv_depth_control.runtime.make_executor``:
the EventsExecutor, or the SingleThreadedExecutor with ``AUV_EXECUTOR=single``), in the same
``spin_once`` loop.

Parameter files must address the nodes by a pattern that matches in a namespace
(``/**/plant_sim:``): a plain ``plant_sim:`` key matches only ``/plant_sim``. bench_load.py
writes such a copy of config/autopilot.yaml. ``-p NODE:NAME:=VALUE`` goes to the node NODE
only (as ``--ros-args -p`` does for the executables).
"""

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import make_executor
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.plant_sim_node import PlantSimNode

NODES = {'plant_sim': PlantSimNode, 'depth_controller': DepthControllerNode,
         'setpoint': SetpointNode}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--ns', required=True, help='namespace of the vehicle, e.g. /auv1')
    ap.add_argument('--params-file', action='append', default=[])
    ap.add_argument('-p', dest='overrides', action='append', default=[],
                    metavar='NODE:NAME:=VALUE')
    a = ap.parse_args(argv)
    rclpy.init()
    executor = make_executor()
    nodes = []
    try:
        for name, cls in NODES.items():
            args = ['--ros-args']
            for f in a.params_file:
                args += ['--params-file', f]
            for o in a.overrides:
                node, _, rest = o.partition(':')
                if node == name:
                    args += ['-p', rest]
            nodes.append(cls(namespace=a.ns, cli_args=args))
            executor.add_node(nodes[-1])
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():    # a callback that raced the shutdown by a signal is not an error
            raise
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

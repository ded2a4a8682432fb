#!/usr/bin/env python3
"""Benchmark: fewer hops in the composed lockstep (issue 12, item "fewer hops"), measured.

    source scripts/env.sh && python bench/bench_hops.py [VARIANTS] [ROUNDS]
    python bench/bench_hops.py default,nosim,decim,internal+nosim,internal+nosim+decim 3

Each variant runs plant_sim, depth_controller (and setpoint) in this process on one executor
(as ``compose``), 120 s at 50 Hz in lockstep (config/autopilot.yaml + sim_lockstep.yaml),
alternating round by round; wall time from the plant's start to its last step. The commands
the plant receives (first per stamp) are compared with the first variant's: a variant that
changes the run says so.

- ``default``: as ``compose --nodes plant controller setpoint``.
- ``nosim``: ``use_sim_time`` off for depth_controller and setpoint (no /clock subscription
  in their TimeSources; in lockstep their stamps come from the state and /clock messages).
- ``decim``: controller_state published every 10th step only (patched here; stands for a
  decimation option of the node).
- ``internal``: no setpoint node; a subclass of the controller samples the setpoint profile
  (the setpoint node's parameters and generator) at each state's stamp before pairing it:
  the setpoint off the critical path (stands for a proposed ``setpoint_source`` option). The
  plant then starts without waiting for a /clock subscriber (``sim.wait_for_subscribers: 0``).

Not a test: the node-file changes these stand for are proposals (see bench/README.md).
"""
import os
import statistics
import sys
import time

import rclpy
from rclpy.context import Context

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.parameters.schema import load_yaml_params
from auv_depth_control.parameters.setpoint import NODE_PARAMS, setpoint_from_params
from auv_depth_control.runtime import make_executor, stamp_to_ns, stamp_to_sec
from auv_depth_control.setpoint import SetpointGenerator
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.plant_sim_node import PlantSimNode

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(REPO, 'config', 'autopilot.yaml'),
         os.path.join(REPO, 'config', 'sim_lockstep.yaml')]
BASE = ['--ros-args', '--params-file', FILES[0], '--params-file', FILES[1],
        '-p', 'plant_sim:sim.duration:=120.0']
VARIANTS = ('default', 'nosim', 'decim', 'internal+nosim', 'internal+nosim+decim')


class InternalSetpointController(DepthControllerNode):
    """Lockstep: the setpoint of t_k sampled here at the state's stamp (no setpoint node)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        sp = load_yaml_params(FILES, 'setpoint', NODE_PARAMS)
        self._generator = SetpointGenerator(setpoint_from_params(sp))
        self._t0 = sp['time_origin']
        self._with_rate = sp['publish_depth_rate']

    def _on_state(self, msg):
        ns = stamp_to_ns(msg.header.stamp)
        if self.lockstep and ns != self._last_cmd_stamp and not self.pairing.is_pending(ns):
            depth, rate, _ = self._generator.sample(stamp_to_sec(msg.header.stamp) - self._t0)
            self.autopilot.on_setpoint(depth, rate if self._with_rate else None,
                                       time.monotonic())
            self.pairing.offer_setpoint(ns)
        super()._on_state(msg)


def run(variant):
    """One lockstep run; returns (wall s, [(stamp ns, delta_s) as the plant received them])."""
    ctx = Context()
    rclpy.init(context=ctx)
    args = list(BASE)
    if 'nosim' in variant:
        args += ['-p', 'depth_controller:use_sim_time:=false',
                 '-p', 'setpoint:use_sim_time:=false']
    if 'internal' in variant:   # no /clock subscriber: start without the checks
        args += ['-p', 'plant_sim:sim.wait_for_subscribers:=0']
    kw = dict(context=ctx, cli_args=args, use_global_arguments=False)
    nodes = []
    if 'internal' in variant:
        ctrl = InternalSetpointController(**kw)
    else:
        nodes.append(SetpointNode(**kw))
        ctrl = DepthControllerNode(**kw)
    nodes.append(ctrl)
    if 'decim' in variant:
        publish, count = ctrl.state_pub.publish, [0]

        def every_tenth(m):
            count[0] += 1
            if count[0] % 10 == 1:
                publish(m)
        ctrl.state_pub.publish = every_tenth
    plant = PlantSimNode(**kw)
    cmds = []
    on_command = plant._on_command

    def record(m):
        cmds.append((stamp_to_ns(m.header.stamp), m.delta_s))
        on_command(m)
    for sub in plant.subscriptions:
        if sub.topic_name.endswith('delta_s_cmd'):
            sub.callback = record
    executor = make_executor(ctx)
    for n in nodes + [plant]:
        executor.add_node(n)
    while not plant.done:
        executor.spin_once(timeout_sec=0.1)
    wall = time.monotonic() - plant._start_wall
    for n in nodes + [plant]:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=ctx)
    return wall, cmds


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    variants = argv[0].split(',') if argv else list(VARIANTS)
    rounds = int(argv[1]) if len(argv) > 1 else 3
    rtf = {v: [] for v in variants}
    ref = None
    for r in range(rounds):
        for v in variants:
            load = os.getloadavg()[0]
            wall, cmds = run(v)
            first = {}
            for stamp, delta in cmds:
                first.setdefault(stamp, delta)
            seq = sorted(first.items())
            ref = seq if ref is None else ref
            rtf[v].append(120.0 / wall)
            print(f'round {r + 1} {v:22s} RTF {120.0 / wall:6.1f}x  commands {len(seq)}  '
                  f'identical to {variants[0]}: {seq == ref}  (load {load:.2f})', flush=True)
    for v in variants:
        ratios = [a / b for a, b in zip(rtf[v], rtf[variants[0]])]
        print(f'{v:22s} RTF median {statistics.median(rtf[v]):6.1f}x  / {variants[0]} per round '
              f'{["%.2f" % x for x in ratios]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

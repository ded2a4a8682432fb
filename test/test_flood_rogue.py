"""A rogue publisher on the controller's ``state`` and on the plant's ``delta_s_cmd`` (issue
18), over real DDS, the rogue a separate process publishing pre-serialized samples
(test/flood_source.py): the incumbent keeps control, not one rogue sample reaches the loop or
the stern plane, and the rogue is reported. Counts, not wall time: which samples were used
(each good sample carries its own depth), how many were refused, what /diagnostics said.

Before the fix (every sample refused while two writers were live) the controller used none
of the good source's samples during the flood and the plant followed whichever controller
spoke last."""

import os
import subprocess
import sys
import threading

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, REPO, stop_processes, wait_for

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode

FLOOD = os.path.join(REPO, 'test', 'flood_source.py')
ROGUE_DEPTH = 5.0        # flood_source.py's depth (the good source is at 3.x m)
ROGUE_DELTA = 0.3        # flood_source.py's command (rad); the good controller sends 0.05


def _env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.path.join(REPO, 'test') + os.pathsep + env.get('PYTHONPATH', '')
    return env


class Good(Node):
    """A 50 Hz state whose depth is different in every sample (3.0 m + k * 0.1 mm), so the
    controller_state says which one the loop used; a 10 Hz setpoint."""

    def __init__(self, context):
        super().__init__('good_plant', context=context)
        self.k, self.sent, self.flooding, self.on = 0, {}, False, True
        self.cs, self.diag = [], []
        self.pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state',
                                 lambda m: self.cs.append((self.flooding, m)), CONTROL_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.diag.append((self.flooding, m)), 10)
        self.create_timer(0.02, self._tick)
        self.create_timer(0.1, lambda: self.sp.publish(DepthSetpoint(depth=3.0)))

    def _tick(self):
        if not self.on:
            return
        m = DepthPlaneState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = 'base_link_frd'
        m.depth = 3.0 + self.k * 1e-4
        self.k += 1
        self.pub.publish(m)
        self.sent[round(m.depth, 6)] = self.flooding


def _flood(env, rate, seconds, kind):
    p = subprocess.Popen([sys.executable, FLOOD, str(rate), str(seconds), '0.3', '--kind', kind],
                         env=env, stdout=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(x.split() for x in p.stdout),
                              daemon=True)
    reader.start()
    return p, lines, reader


@pytest.mark.parametrize('kind', ['valid', 'dup', 'garbage'])
def test_a_state_flood_never_reaches_the_loop_and_the_incumbent_keeps_control(
        ros_context, executor, domain_id, tmp_path, kind):
    env = _env(domain_id)
    log = open(tmp_path / 'controller.log', 'w')
    ctrl = subprocess.Popen(
        [os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                      'depth_controller'),
         *params_args(AUTOPILOT_YAML, overrides=['diagnostics_period:=0.2',
                                                 'state.frozen_timeout:=0.0'])],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    procs = [ctrl]
    try:
        good = Good(ros_context)
        executor.add_node(good)
        assert wait_for(lambda: sum(not m.failsafe_active for _, m in good.cs) > 25, 60.0,
                        executor), 'no closed loop before the flood'
        flood, lines, reader = _flood(env, 3000, 3.0, kind)
        procs.append(flood)
        assert wait_for(lambda: lines, 30.0, executor), 'the flood did not start'
        good.flooding = True
        assert wait_for(lambda: flood.poll() is not None, 60.0, executor)
        good.flooding = False
        reader.join(5.0)
        sent = int(lines[-1][0])
        # what the controller said once the flood's samples had all come in
        assert wait_for(lambda: sum(not f for f, _ in good.cs[-5:]) == 5, 10.0, executor)
    finally:
        stop_processes(procs)
        log.close()
    during = [m for f, m in good.cs if f]
    used = {round(m.depth, 6) for m in during}
    good_during = {d for d, f in good.sent.items() if f}
    print(f'{kind}: flood {sent} samples; {len(during)} steps during it, '
          f'{sum(m.failsafe_active for m in during)} failsafe; good samples sent '
          f'{len(good_during)}, used {len(used & good_during)}; rejected '
          f'{during[-1].rejected_state_samples - during[0].rejected_state_samples}')
    assert sent > 3000, sent
    # Not one rogue sample reached the loop (every step ran on a good sample's depth).
    assert all(round(m.depth, 6) in good.sent for _, m in good.cs if not m.failsafe_active)
    assert ROGUE_DEPTH not in {round(m.depth, 6) for _, m in good.cs}
    # The incumbent kept control: most of its samples during the flood were used (before the
    # fix: none), and the loop stayed out of the failsafe for most steps.
    assert len(used & good_during) >= 0.6 * len(good_during), (len(used), len(good_during))
    assert sum(not m.failsafe_active for m in during) >= 0.8 * len(during)
    # Reported: /diagnostics ERROR naming the topic while the rogue was live, and counted.
    errors = [m.status[0].message for f, m in good.diag if f
              and m.status[0].level == DiagnosticStatus.ERROR]
    assert any('live publishers on state' in e for e in errors), errors[-3:]
    refused = during[-1].rejected_state_samples - during[0].rejected_state_samples
    assert refused >= 0.5 * sent, (refused, sent)


def test_a_runaway_incumbent_repeating_its_last_sample_is_refused_before_decoding(
        ros_context, executor, domain_id, tmp_path):
    """The plant itself runs away: the same bytes as its last sample, thousands of times
    (its own writer, so the incumbent rule does not apply): each is refused as a duplicate
    (counted, never used a second time), and the loop goes to its failsafe on stale data,
    then back when fresh samples come."""
    env = _env(domain_id)
    log = open(tmp_path / 'controller.log', 'w')
    ctrl = subprocess.Popen(
        [os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                      'depth_controller'),
         *params_args(AUTOPILOT_YAML, overrides=['state.frozen_timeout:=0.0'])],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        good = Good(ros_context)
        executor.add_node(good)
        assert wait_for(lambda: sum(not m.failsafe_active for _, m in good.cs) > 25, 60.0,
                        executor), 'no closed loop'
        from rclpy.serialization import serialize_message
        good.on = False              # the plant's own timer stops; it repeats one sample
        m = DepthPlaneState()
        m.header.stamp = good.get_clock().now().to_msg()
        m.depth = 3.25
        data = serialize_message(m)
        good.pub.publish(data)       # accepted once (fresh)
        assert wait_for(lambda: any(round(c.depth, 6) == 3.25 for _, c in good.cs), 10.0,
                        executor)
        r0 = good.cs[-1][1].rejected_state_samples
        n = 0
        for _ in range(60):          # 3000 repeats in bursts, spinning in between
            for _ in range(50):
                good.pub.publish(data)
            n += 50
            executor.spin_once(timeout_sec=0.0)
        assert wait_for(lambda: any(c.failsafe_active for _, c in good.cs[-20:]), 10.0,
                        executor)
        # (the writer's KEEP_LAST 100 history drops part of each burst before delivery)
        assert wait_for(lambda: good.cs[-1][1].rejected_state_samples - r0 >= 100,
                        10.0, executor), (good.cs[-1][1].rejected_state_samples - r0, n)
        # never used a second time: no step ran on a newer state than 3.25 m's meanwhile
        assert all(round(c.depth, 6) == 3.25 for f, c in good.cs[-10:] if not c.failsafe_active)
        good.on = True
        assert wait_for(lambda: not good.cs[-1][1].failsafe_active, 10.0, executor)
        log.flush()
    finally:
        stop_processes([ctrl])
        log.close()
    text = open(tmp_path / 'controller.log').read()
    # Refused as a duplicate before decoding; or, when the writer's history dropped so many
    # that its numbers jumped faster than it ever sent, as another writer (also undecoded).
    assert 'the same sample again (duplicate)' in text or 'live publishers on state' in text


def test_a_command_flood_never_reaches_the_stern_plane(ros_context, executor, domain_id):
    env = _env(domain_id)
    plant = PlantSimNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['actuator.command_timeout:=0.0']))
    ctl = Node('good_controller', context=ros_context)
    pub = ctl.create_publisher(SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS)
    sent = [0]
    applied = []

    def send():
        m = SternPlaneCommand(delta_s=0.05)
        m.header.stamp = ctl.get_clock().now().to_msg()
        pub.publish(m)
        sent[0] += 1
        applied.append(plant.command)
    ctl.create_timer(0.02, send)
    for n in (plant, ctl):
        executor.add_node(n)
    assert wait_for(lambda: plant.command == 0.05 and plant.commands_received > 20, 20.0,
                    executor)
    received0, sent0, k0 = plant.commands_received, sent[0], len(applied)
    flood, lines, reader = _flood(env, 2000, 3.0, 'cmd')
    try:
        assert wait_for(lambda: lines, 30.0, executor), 'the flood did not start'
        assert wait_for(lambda: flood.poll() is not None, 60.0, executor)
        reader.join(5.0)
        assert wait_for(lambda: plant.command_sources == 1, 10.0, executor)
    finally:
        stop_processes([flood])
    rogue = int(lines[-1][0])
    received = plant.commands_received - received0
    print(f'command flood {rogue}; good sent {sent[0] - sent0}, plant took {received}, '
          f'refused {plant.other_controller_commands}')
    assert rogue > 2000
    assert ROGUE_DELTA not in applied[k0:] and plant.command == 0.05
    # Only the good controller's commands were taken (before the fix: the rogue's too).
    assert received <= sent[0] - sent0
    # The flood reached the plant and was refused there. Not a share of what was sent: the
    # plant's reader keeps the last 100 (CONTROL_QOS), so a starved test process loses part of
    # the flood before it reads it (2924 of 5868 refused seen at load 13).
    assert plant.other_controller_commands >= 0.1 * rogue, (plant.other_controller_commands,
                                                            rogue)

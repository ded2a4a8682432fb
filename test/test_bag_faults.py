"""Bag faults (issue 10): a bag holding garbage bytes, a disk that fills up while recording,
a recorder started before the run, a wrong-type publisher seen first.

- garbage: replay_check reports the undecodable messages in one line (topic, bag time,
  reason), goes on with the rest and exits 1 (before the fix: a deserialization traceback).
"""

from rclpy.serialization import serialize_message
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML
from rosbags.rosbag2 import Writer

from auv_depth_control.bag.definitions import message_definition, type_hash
from auv_depth_control.bag.replay import main as replay_main
from auv_interfaces.msg import DepthPlaneState, DepthSetpoint, SternPlaneCommand

TYPES = {'/state': ('auv_interfaces/msg/DepthPlaneState', DepthPlaneState),
         '/depth_setpoint': ('auv_interfaces/msg/DepthSetpoint', DepthSetpoint),
         '/delta_s_cmd': ('auv_interfaces/msg/SternPlaneCommand', SternPlaneCommand)}


def _small_bag(path, garbage_at=()):
    """Ten lockstep steps (state, setpoint, command of each stamp); the state of each step
    in ``garbage_at`` replaced by junk bytes."""
    with Writer(path, version=9) as w:
        conns = {}
        for topic, (name, _) in TYPES.items():
            msgdef = message_definition(name)
            conns[topic] = w.add_connection(topic, name, msgdef=msgdef,
                                            rihs01=type_hash(name, msgdef))
        for k in range(10):
            t = k * 20_000_000
            msgs = {'/state': DepthPlaneState(), '/depth_setpoint': DepthSetpoint(depth=1.0),
                    '/delta_s_cmd': SternPlaneCommand()}
            for topic, m in msgs.items():
                m.header.stamp.nanosec = t
                data = serialize_message(m)
                if topic == '/state' and k in garbage_at:
                    data = b'\x00\x01\x00\x00' + b'\xff' * 7
                w.write(conns[topic], t + 1, data)


def test_replay_check_reports_garbage_in_one_line_and_goes_on(tmp_path, capsys):
    bag = tmp_path / 'garbage'
    _small_bag(bag, garbage_at=(3, 7))
    rc = replay_main([str(bag), '--params-file', AUTOPILOT_YAML, '--params-file',
                      LOCKSTEP_YAML])
    out = capsys.readouterr()
    text = out.out + out.err
    assert rc == 1, text
    assert 'Traceback' not in text
    bad = [line for line in text.splitlines() if 'could not be decoded' in line]
    assert len(bad) == 1, text
    assert bad[0].startswith('2 messages') and '/state at bag time 0.060000001 s' in bad[0]
    assert 'states 8' in text     # the other states were read

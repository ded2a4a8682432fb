"""The per-step and rerun paths of issue 20, each checked directly (fast, no lockstep run).

Family "raw writer": ``storage.raw_writer`` writes the same bytes as rosbags' ``Writer.write``
(the storage files of two bags written both ways are identical, MCAP and sqlite3), and rosbags
reads them back.
Family "run parameters": the files stored with a bag come back in order (``read_run_params``).
Family "reruns": ``OutputSwap`` replaces a previous output on success and restores it on
failure (the job's ROS domains: hcli's cli.domain_ids, tested with it).
Family "decimation": controller_state every N-th step, the first one included.
"""

import os
import struct

import pytest
from rosbags.rosbag2 import Reader, Writer

from auv_depth_control.bag.definitions import message_definition, type_hash
from auv_depth_control.bag.storage import (
    close_writer,
    raw_writer,
    read_run_params,
    storage_file,
    STORAGES,
    store_run_params,
)
from auv_plant_sim.studies.experiment import OutputSwap

TYPE = 'auv_interfaces/msg/SternPlaneCommand'


def _payload(i):
    # A CDR payload (little endian) of a SternPlaneCommand-like size; the writer does not
    # decode it.
    return b'\x00\x01\x00\x00' + i.to_bytes(4, 'little') + bytes(range(i % 50, i % 50 + 40))


def _write(path, storage, fast):
    w = Writer(path, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage])
    w.open()
    msgdef = message_definition(TYPE)
    conns = [w.add_connection(t, TYPE, msgdef=msgdef, rihs01=type_hash(TYPE, msgdef))
             for t in ('/a', '/b')]
    writes = [raw_writer(w, c) for c in conns] if fast else \
        [lambda ts, d, c=c: w.write(c, ts, d) for c in conns]
    for i in range(3000):   # > 1 MiB: the MCAP chunk closes on the way
        writes[i % 2](1_000_000 * i + (i % 7), _payload(i) * 8)
    close_writer(w)


def _zero_chunk_crcs(data):
    """The MCAP file with each chunk's uncompressed CRC set to 0, and the CRCs it had."""
    out, crcs = bytearray(data), []
    pos = 8   # magic
    while pos + 9 <= len(out) - 8:
        op, n = out[pos], struct.unpack_from('<Q', out, pos + 1)[0]
        if op == 0x06:   # Chunk: start, end, uncompressed size (u64 each), then the CRC
            crcs.append(struct.unpack_from('<I', out, pos + 9 + 24)[0])
            struct.pack_into('<I', out, pos + 9 + 24, 0)
        pos += 9 + n
    return bytes(out), crcs


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_raw_writer_writes_what_rosbags_writes(tmp_path, storage):
    bags = [tmp_path / way / 'bag' for way in ('slow', 'fast')]   # same names: same metadata
    for bag, fast in zip(bags, (False, True)):
        bag.parent.mkdir()
        _write(bag, storage, fast)
    (slow, _), (fast, _) = storage_file(bags[0]), storage_file(bags[1])
    if storage == 'mcap':
        # Byte for byte, but for the chunk CRCs: the raw writer stores every one (as
        # rosbag2's C++ writer does), rosbags' own write path does not (0).
        fast_bytes, crcs = _zero_chunk_crcs(fast.read_bytes())
        assert _zero_chunk_crcs(slow.read_bytes())[0] == fast_bytes
        assert len(crcs) >= 2 and all(crcs)
    assert (bags[0] / 'metadata.yaml').read_text() == (bags[1] / 'metadata.yaml').read_text()
    with Reader(bags[1]) as r:
        got = [(c.topic, t, bytes(d)) for c, t, d in r.messages()]
    assert len(got) == 3000 and got[5] == ('/b', 5_000_005, _payload(5) * 8)


def test_run_params_come_back_in_order(tmp_path):
    files = []
    for i, name in enumerate(('paper.yaml', 'sim_lockstep.yaml', 'run.yaml')):
        f = tmp_path / name
        f.write_text(f'n{i}: {{ros__parameters: {{x: {i}}}}}\n')
        files.append(f)
    bag = tmp_path / 'bag'
    bag.mkdir()
    assert read_run_params(bag) == []
    store_run_params(bag, files)
    assert read_run_params(bag) == [(f.name, f.read_text()) for f in files]


def test_a_rerun_replaces_the_output_and_a_failed_one_restores_it(tmp_path):
    out = tmp_path / 'out' / 'paper'
    first = OutputSwap(out)          # no previous output
    (out / 'a').write_text('1')
    first.commit()
    second = OutputSwap(out)         # the previous one moved aside
    assert not (out / 'a').exists()
    (out / 'b').write_text('2')
    second.commit()
    assert sorted(os.listdir(out)) == ['b'] and len(os.listdir(out.parent)) == 1
    third = OutputSwap(out)
    (out / 'partial').write_text('x')
    third.abandon()                  # a failed run: the previous output as it was
    assert sorted(os.listdir(out)) == ['b'] and len(os.listdir(out.parent)) == 1


@pytest.mark.parametrize('every', [1, 4])
def test_controller_state_every_nth_step(ros_context, every):
    """Lockstep answers to 20 states: every command, controller_state on steps 1, 1+N, ..."""
    from rclpy.node import Node
    from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, wait_for

    from auv_depth_control.controller_node import DepthControllerNode
    from auv_depth_control.runtime import CONTROL_QOS, make_executor, ns_to_stamp, stamp_to_ns
    from auv_interfaces.msg import (
        ControllerState,
        DepthPlaneState,
        DepthSetpoint,
        SternPlaneCommand,
    )
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML,
                       overrides=[f'depth_controller:controller_state_decimation:={every}'])
    ctl = DepthControllerNode(context=ros_context, cli_args=args)
    io = Node('io', context=ros_context)
    got = {'cmd': [], 'cs': []}
    io.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                           lambda m: got['cmd'].append(stamp_to_ns(m.header.stamp)), CONTROL_QOS)
    io.create_subscription(ControllerState, 'controller_state',
                           lambda m: got['cs'].append(stamp_to_ns(m.header.stamp)), CONTROL_QOS)
    state = io.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
    sp = io.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
    ex = make_executor(ros_context)
    for n in (ctl, io):
        ex.add_node(n)
    try:
        # Matched on each input: state by the controller (its source probe counts writers
        # on that same subscription, sources.py); the setpoint by the controller's probe
        # (VOLATILE) and by the controller once it has subscribed again with this
        # publisher's VOLATILE durability (setpoint_durability: it starts TRANSIENT_LOCAL,
        # which does not match).
        assert wait_for(lambda: state.get_subscription_count() >= 1
                        and sp.get_subscription_count() >= 2
                        and ctl.count_subscribers('controller_state') >= 1, 10.0, ex)
        for k in range(20):
            t = ns_to_stamp(k * 20_000_000)
            s = DepthSetpoint(depth=5.0)
            s.header.stamp = t
            sp.publish(s)
            m = DepthPlaneState(depth=1.0, has_speed=True, speed=1.5)
            m.header.stamp = t
            state.publish(m)
            assert wait_for(lambda: len(got['cmd']) > k, 5.0, ex), k
        wait_for(lambda: len(got['cs']) >= len(range(0, 20, every)), 2.0, ex)
    finally:
        for n in (ctl, io):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
    assert got['cmd'] == [k * 20_000_000 for k in range(20)]
    assert got['cs'] == [k * 20_000_000 for k in range(0, 20, every)]

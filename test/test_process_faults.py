"""Process faults: each node killed with SIGKILL and restarted with the same command line.

Wall-clock mode (config/autopilot.yaml as shipped: plant integrating at 100 Hz and publishing
the state at 50 Hz, controller timer at 50 Hz, ``watchdog.timeout`` 0.5 s,
``failsafe.delta_s`` 0.0). Each node runs in its own process, started from the path `ros2 run`
uses, next to a ``recorder`` process writing a sqlite3 bag into ``tmp_path``; a probe node in
the test process subscribes ``state``, ``depth_setpoint``, ``delta_s_cmd`` and
``controller_state``. One test per victim, each on its own ROS_DOMAIN_ID with discovery on
this host only.

What the others do (checked, and the times printed):

- **plant killed**: the controller's state goes stale. Within ``watchdog.timeout`` + one
  control period + MARGIN of the kill it publishes the safe command (``failsafe_active``,
  reason "state older than ...", ``delta_s`` = ``failsafe.delta_s`` on ``delta_s_cmd``) and
  keeps publishing it at 50 Hz while the plant is down. After the plant is restarted
  (a fresh simulation from the initial state) control resumes with no manual step.
- **setpoint killed**: the same through setpoint staleness (reason "setpoint older than ...").
- **controller killed**: nothing commands the plant any more; it holds its last command (ZOH)
  and keeps publishing the state (no gap of MAX_GAP; at least half its 50 Hz even on a loaded
  machine). Checked exactly: every pair of consecutive state
  samples after the kill is two 10 ms integration steps of the table1 model with the last
  command the probe saw held (1e-9). After the restart the new controller first reports
  "no state received" / "no setpoint received" (safe command) and then controls: its
  controller_state flows with ``failsafe_active`` False.

The kill -> safe command bound is ``watchdog.timeout`` (the last state or setpoint arrived at
most at the kill) + one control period (the watchdog is evaluated at the controller's timer
ticks) + MARGIN (0.05 s) for the lateness of that timer callback and the publish call: about
1 ms on an idle machine; 0.05 s leaves room for a loaded 2-CPU machine running five Python
processes. It is checked on the controller's own stamp of the step (its system clock, the
clock of the kill time); the publish time of the failsafe message (its DDS source timestamp)
follows within MARGIN; the probe's reception adds this test process's own scheduling and is
only printed. When the machine did not run the controller in time (the deciding tick came
late: its stamp minus the previous step's, minus one period), that lateness is added to the
bound and printed: a starved process is not a slow watchdog (seen with a paper experiment
running beside: up to 0.3 s). That allowance cannot hide a slow loop: the controller's median
step interval over the STEADY steps before the deciding one is at most 1.5 periods (a median
holds on a loaded machine; a loop slow by design does not pass). A lower bound
(``watchdog.timeout`` minus two state periods) catches a watchdog that fires early.

The bag: the fault starts only once the recorder has every topic on disk (its .db3 polled
read-only), and the recorder is stopped (SIGINT: exit 0, metadata.yaml) only once it has
messages of the restarted node too. The bag is read with rosbags' AnyReader, which decodes
the custom types from the definitions stored in the bag. By the publishers' stamps: every
topic is present before the fault and after the restart; the killed node's topics have one
gap covering its outage; every other topic has no gap of MAX_GAP across it; no message is in
it twice; it is intact: for each of the four control topics, every message the probe received
while both were matched is in the bag (a restarted node is a new writer, which the recorder
may match some 0.5 s after the probe); its counts are plausible (at least half of 50 Hz x up
time: a rate check tighter than that measures the machine's load, the comparison with the
probe is the exact one); and the controller_state stamped during a plant or setpoint outage
carries the failsafe.

Run time: about 10-15 s per victim (process start-up and DDS discovery are most of it).
"""

import os
from pathlib import Path
import signal
import sqlite3
import subprocess
import sys
import time
import warnings

from ament_index_python.packages import get_package_prefix
import pytest
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, wait_for
from rosbags.highlevel import AnyReader

from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
from auv_depth_control.parameters.schema import load_yaml_params
from auv_depth_control.runtime import CONTROL_QOS, stamp_to_sec
from auv_interfaces.msg import (
    ControllerState,
    DepthPlaneState,
    DepthSetpoint,
    SternPlaneCommand,
)
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.simulator import DepthPlanePlant

# On the workers with the other tests: every wait is on a condition with a timeout that only
# catches a hang, and the detection bound is judged on the controller's own stamps with its
# lateness at the deciding tick allowed (see the module docstring); the times are printed, and
# bench/latency.py measures them.

_CTRL = load_yaml_params([AUTOPILOT_YAML], 'depth_controller', CONTROLLER_PARAMS)
_PLANT = load_yaml_params([AUTOPILOT_YAML], 'plant_sim', PLANT_PARAMS)
# The exact ZOH check needs the plant's whole state in its measurements: the ideal actuator
# (no lag, no rate limit) and no actuator-side command timeout (the shipped defaults since
# issue 10 are a real stern plane's; test_actuator.py covers them).
IDEAL_HOLD = ('plant_sim:actuator.limit:=0.0', 'plant_sim:actuator.rate_limit:=0.0',
              'plant_sim:actuator.time_constant:=0.0', 'plant_sim:actuator.command_timeout:=0.0',
              # a setpoint holds until replaced by default; here it goes stale like the state
              f'depth_controller:setpoint.timeout:={_CTRL["watchdog.timeout"]}')
TIMEOUT = _CTRL['watchdog.timeout']          # 0.5 s
SAFE = _CTRL['failsafe.delta_s']             # 0.0 rad
PERIOD = 1.0 / _CTRL['rate_hz']              # 0.02 s
STATE_PERIOD = 1.0 / _PLANT['sim.publish_rate_hz']
MARGIN = 0.05                                # s, see the module docstring
# A stream "keeps coming" when no gap between its stamps reaches MAX_GAP = the watchdog timeout:
# no consumer's watchdog trips. (On this shared 2-CPU machine a process start-up next to five
# running nodes has stalled a 50 Hz timer for up to 0.32 s; the largest gaps are printed.)
MAX_GAP = TIMEOUT                            # s
OUTAGE = 1.0                                 # s a victim stays dead
START_TIMEOUT = 30.0                         # s for process start-up and discovery
STEADY = 25                                  # messages (0.5 s) that must agree after a change
# rclpy shuts the context down from its signal handler while a timer callback may be publishing;
# the nodes' run_node() (auv_depth_control/runtime.py) catches only KeyboardInterrupt and
# ExternalShutdownException, so that RCLError ends the process with exit 1 (see the report).
SHUTDOWN_RACE = "publisher's context is invalid"

NODES = {  # name -> (package, executable)
    'plant': ('auv_plant_sim', 'plant_sim'),
    'controller': ('auv_depth_control', 'depth_controller'),
    'setpoint': ('auv_depth_control', 'setpoint'),
}
BAG_TOPICS = ('/state', '/depth_setpoint', '/delta_s_cmd', '/controller_state', '/diagnostics')
TOPICS_OF = {'plant': ['/state'], 'controller': ['/delta_s_cmd', '/controller_state'],
             'setpoint': ['/depth_setpoint']}


def executable(package, name):
    path = os.path.join(get_package_prefix(package), 'lib', package, name)
    assert os.access(path, os.X_OK), path
    return path


class NodeProcess:
    """One node process: ``kill9`` it, ``start`` it again with the same command line."""

    def __init__(self, name, cmd, env, log_dir):
        self.name, self.cmd, self.env, self.log_dir = name, cmd, env, log_dir
        self.proc, self.starts = None, 0
        self.start()

    def start(self):
        self.starts += 1
        log = open(self.log_dir / f'{self.name}.{self.starts}.log', 'w')
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=log,
                                     stderr=subprocess.STDOUT)
        log.close()
        return time.monotonic(), time.time()

    def kill9(self):
        t = time.monotonic(), time.time()
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)
        return t

    def stop(self, sig=signal.SIGTERM):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def log(self):
        return '\n'.join(p.read_text() for p in sorted(self.log_dir.glob(f'{self.name}.*.log')))


class Probe(Node):
    """(monotonic arrival, message) of the state, setpoint, command and controller_state
    streams, and each message's publish time (DDS source timestamp, system clock, s) by
    topic and stamp: when a node published, whatever this process's own scheduling delay."""

    def __init__(self, context):
        super().__init__('fault_probe', context=context)
        self.state, self.sp, self.cmd, self.cs = [], [], [], []
        self.published = {}
        for cls, topic, store in ((DepthPlaneState, 'state', self.state),
                                  (DepthSetpoint, 'depth_setpoint', self.sp),
                                  (SternPlaneCommand, 'delta_s_cmd', self.cmd),
                                  (ControllerState, 'controller_state', self.cs)):
            self.published['/' + topic] = {}
            self.create_subscription(
                cls, topic, lambda m, i, s=store, p=self.published['/' + topic]:
                self._on(s, p, m, i), CONTROL_QOS)

    @staticmethod
    def _on(store, published, m, info):
        store.append((time.monotonic(), m))
        published[stamp_to_sec(m.header.stamp)] = info['source_timestamp'] * 1e-9

    def cs_after(self, t):
        return [(a, m) for a, m in self.cs if a > t]


def _first(items, pred):
    return next((x for x in items if pred(x)), None)


def _zoh_errors(states, command):
    """Largest deviation of each state sample from two 10 ms steps of the configured plant
    from the previous sample with ``command`` held."""
    model = plant_from_params(_PLANT)[0]
    substeps = int(round(_PLANT['sim.rate_hz'] / _PLANT['sim.publish_rate_hz']))
    plant = DepthPlanePlant(model, 1.0 / _PLANT['sim.rate_hz'])
    errs = []
    for prev, nxt in zip(states, states[1:]):
        plant.reset((prev.pitch_rate, prev.depth, prev.pitch))
        for _ in range(substeps):
            plant.step(command)
        m = plant.measure()
        errs.append(max(abs(m.depth - nxt.depth), abs(m.pitch - nxt.pitch),
                        abs(m.pitch_rate - nxt.pitch_rate), abs(m.depth_rate - nxt.depth_rate)))
    return errs


def _read_bag(bag):
    """{topic: [(bag time s, decoded message)]} with AnyReader (types from the bag)."""
    out = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t * 1e-9, r.deserialize(raw, c.msgtype)))
    return out


def _on_disk(bag):
    """{topic: (count, latest bag time s)} flushed to the recorder's .db3 so far ({} while
    unreadable): the recorder's own view of what it has matched."""
    dbs = sorted(Path(bag).glob('*.db3'))
    if not dbs:
        return {}
    try:
        con = sqlite3.connect(f'file:{dbs[0]}?mode=ro', uri=True, timeout=0.05)
        try:
            rows = con.execute('SELECT t.name, count(*), max(m.timestamp) FROM messages m '
                               'JOIN topics t ON m.topic_id = t.id GROUP BY t.name').fetchall()
        finally:
            con.close()
    except sqlite3.Error:    # locked during a commit, or the tables not there yet
        return {}
    return {name: (n, ts * 1e-9) for name, n, ts in rows}


def _gaps(times, t0, t1):
    """Gaps (start, end) between consecutive times, for those that overlap [t0, t1]."""
    return [(a, b) for a, b in zip(times, times[1:]) if b > t0 and a < t1]


# Discovery has settled (the kill waits for it, see the test's docstring): the probe's graph
# shows at least these endpoints, by node, and has shown them while every reader received
# SETTLE further states from the plant.
ENDPOINTS = {  # topic -> (publishing nodes, subscribing nodes)
    '/state': ({'plant_sim'}, {'depth_controller', 'recorder', 'fault_probe'}),
    '/depth_setpoint': ({'setpoint'}, {'depth_controller', 'recorder', 'fault_probe'}),
    '/delta_s_cmd': ({'depth_controller'}, {'plant_sim', 'recorder', 'fault_probe'}),
    '/controller_state': ({'depth_controller'}, {'recorder', 'fault_probe'}),
}
SETTLE = 50                                  # state steps (1 s at 50 Hz)


class _Settled:
    """Callable condition: True once the graph has shown every ENDPOINTS entry and, since it
    first did (unchanged), the probe has received SETTLE states, the recorder has SETTLE more
    /state on disk, and the controller has reported SETTLE non-failsafe steps whose ``depth``
    are states the probe received from the plant (the controller reads them)."""

    def __init__(self, probe, bag):
        self.probe, self.bag, self.since = probe, bag, None

    def _graph_complete(self):
        for topic, (pubs, subs) in ENDPOINTS.items():
            have_p = {i.node_name for i in self.probe.get_publishers_info_by_topic(topic)}
            have_s = {i.node_name for i in self.probe.get_subscriptions_info_by_topic(topic)}
            if not (pubs <= have_p and subs <= have_s):
                return False
        return True

    def __call__(self):
        p = self.probe
        if not self._graph_complete():
            self.since = None
            return False
        if self.since is None:
            self.since = (len(p.state), len(p.cs), _on_disk(self.bag).get('/state', (0,))[0])
            return False
        n_state, n_cs, n_disk = self.since
        cs = [m for _, m in p.cs[n_cs:]]
        depths = {m.depth for _, m in p.state}
        return (len(p.state) - n_state >= SETTLE
                and _on_disk(self.bag).get('/state', (0,))[0] - n_disk >= SETTLE
                and len(cs) >= SETTLE and not any(m.failsafe_active for m in cs)
                and all(m.depth in depths for m in cs[-SETTLE:]))


@pytest.mark.parametrize('victim', ['plant', 'setpoint', 'controller'])
def test_kill_9_and_restart(victim, ros_context, executor, domain_id, tmp_path):
    """SIGKILL one node, restart it: the others react as documented, control resumes, the bag
    recorded across the fault is intact.

    The kill comes only once discovery has settled (``_Settled``: the graph shows every
    expected endpoint and every reader has received SETTLE more states from the plant since).
    A process killed while discovery is still running can stall Fast DDS's shared-memory
    delivery of the plant's state to the other readers for up to ~1 s (its shared-memory
    health-check timeout, 1000 ms by default), on main as with the faster start-up:
    ``bench/kill9_stall.py`` measured 3 of 8 kills made ~1 s after the start stalling, 0 of 50
    later ones (main); with the faster start-up 3 of 150 later kills still do. That is a
    limitation of the transport (docs/running.md), not of the nodes; this test checks what the
    nodes hold once the graph is up, and can still (rarely) meet that stall.
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    args = params_args(AUTOPILOT_YAML, overrides=IDEAL_HOLD)
    probe = Probe(ros_context)
    executor.add_node(probe)
    bag = tmp_path / 'bag'
    procs = {}
    try:
        procs['recorder'] = NodeProcess(
            'recorder', [executable('auv_depth_control', 'recorder'), '-o', str(bag),
                         '-s', 'sqlite3',   # read while recording (_on_disk); mcap is default
                         '--discovery-period', '0.05', '--flush-period', '0.2'], env, tmp_path)
        for name, (pkg, exe) in NODES.items():
            # No delta_s rate limit on the controller: the failsafe command is then reached in
            # one period and the test times detection alone (the rate-limited approach to it is
            # tested in auv_plant_sim/test/test_safety.py).
            extra = ['-p', 'delta_rate_limit:=0.0'] if name == 'controller' else []
            procs[name] = NodeProcess(name, [executable(pkg, exe)] + args + extra, env,
                                      tmp_path)

        def controlling(since=0.0):
            cs = probe.cs_after(since)
            return len(cs) >= STEADY and not any(m.failsafe_active for _, m in cs[-STEADY:])

        assert wait_for(controlling, START_TIMEOUT, executor), \
            f'control never started (domain {domain_id}):\n' + procs['controller'].log()
        # The recorder has every topic on disk, and recent (its subscriptions are matched).
        assert wait_for(lambda: all(_on_disk(bag).get(t, (0, 0.0))[1] > time.time() - 0.5
                                    for t in BAG_TOPICS), START_TIMEOUT, executor), \
            f'recorder: {_on_disk(bag)}'
        t_recording = time.monotonic()
        assert wait_for(lambda: len(probe.cs_after(t_recording)) >= 50, 5.0, executor)
        # Discovery settled before the kill (Fast DDS's shared-memory stall, see the docstring).
        settled, t_wait = _Settled(probe, bag), time.monotonic()
        assert wait_for(settled, START_TIMEOUT, executor), \
            ('discovery never settled', settled._graph_complete(), settled.since)
        n_state, n_cmd = len(probe.state), len(probe.cmd)
        (t_kill, w_kill) = procs[victim].kill9()
        print(f'{victim} killed {t_kill - probe.cs[0][0]:.2f} s after the first '
              f'controller_state ({t_kill - t_wait:.2f} s of it waiting for discovery to '
              f'settle)', file=sys.stderr)

        if victim in ('plant', 'setpoint'):
            topic = 'state' if victim == 'plant' else 'setpoint'
            assert wait_for(lambda: _first(probe.cs_after(t_kill),
                                           lambda x: x[1].failsafe_active),
                            TIMEOUT + 3.0, executor), 'no failsafe after the kill'
            a_fs, m_fs = _first(probe.cs_after(t_kill), lambda x: x[1].failsafe_active)
            fs_stamp = stamp_to_sec(m_fs.header.stamp)
            decided = fs_stamp - w_kill                                    # controller's clock
            published = probe.published['/controller_state'][fs_stamp] - w_kill   # on the wire
            seen = a_fs - t_kill                                           # at the probe
            # The controller's own lateness at the deciding tick (stamps of this step and the
            # one before): a process the machine did not schedule in time is not a slow
            # watchdog. It is allowed on top of the bound, and printed.
            i_fs = next(i for i, x in enumerate(probe.cs) if x[1] is m_fs)
            prev = probe.cs[i_fs - 1][1]
            stall = max(0.0, fs_stamp - stamp_to_sec(prev.header.stamp) - PERIOD)
            before = sorted(stamp_to_sec(m.header.stamp) for _, m in
                            probe.cs[max(0, i_fs - STEADY - 1):i_fs])
            steps = sorted(b - a for a, b in zip(before, before[1:]))
            assert topic in m_fs.failsafe_reason, m_fs.failsafe_reason
            assert m_fs.delta_s == SAFE
            assert TIMEOUT - 2 * STATE_PERIOD <= decided, decided
            assert decided <= TIMEOUT + PERIOD + MARGIN + stall, (decided, stall)
            assert steps[len(steps) // 2] <= 1.5 * PERIOD, steps   # the loop at its rate
            assert published - decided <= MARGIN, (published, decided)
            # The safe command on delta_s_cmd, and nothing else until the restart.
            assert wait_for(lambda: len(probe.cs_after(a_fs)) >= STEADY
                            and time.monotonic() >= t_kill + OUTAGE, 5.0, executor)
            cmd = _first(probe.cmd, lambda x: x[1].header.stamp == m_fs.header.stamp)
            assert cmd is not None and cmd[1].delta_s == SAFE
            assert all(m.failsafe_active and m.delta_s == SAFE for _, m in probe.cs_after(a_fs))
            assert all(c.delta_s == SAFE for a, c in probe.cmd if a > cmd[0])
            print(f'{victim} killed: safe command decided {decided * 1e3:.0f} ms after the '
                  f'kill (controller stamp), published {published * 1e3:.0f} ms (DDS source '
                  f'timestamp; bound {(TIMEOUT + PERIOD + MARGIN) * 1e3:.0f} ms + the '
                  f"controller's lateness at that tick, {stall * 1e3:.0f} ms), received by the "
                  f'probe {seen * 1e3:.0f} ms after it', file=sys.stderr)
        else:
            last_cmd = probe.cmd[-1][1].delta_s if probe.cmd else None
            assert last_cmd is not None
            assert wait_for(lambda: time.monotonic() >= t_kill + OUTAGE, 5.0, executor)
            # Judged on the controller's own stamps (its clock at each step), not on arrival:
            # a starved probe may take a state the controller sent before it died late.
            late = [m for _, m in probe.cs if stamp_to_sec(m.header.stamp) > w_kill + MARGIN]
            assert not late, 'controller_state stamped after the kill'
            states = [m for a, m in probe.state if a > t_kill + MARGIN]
            # The state keeps coming (at 50 Hz; at least half of it on a loaded machine) ...
            expected = (OUTAGE - MARGIN) / STATE_PERIOD
            assert len(states) >= 0.5 * expected, (len(states), expected)
            stamps = [stamp_to_sec(m.header.stamp) for m in states]
            assert max(b - a for a, b in zip(stamps, stamps[1:])) < MAX_GAP
            # ... and the plant integrates the last command held (exact ZOH, 1e-9).
            errs = _zoh_errors(states, last_cmd)
            assert max(errs) < 1e-9, (max(errs), last_cmd)
            print(f'controller killed: {len(states)} state samples in the next '
                  f'{OUTAGE - MARGIN:.2f} s, each two steps from the previous with '
                  f'delta_s = {last_cmd:.6f} held (max deviation {max(errs):.1e})',
                  file=sys.stderr)

        t_restart, w_restart = procs[victim].start()
        assert wait_for(lambda: _first(probe.cs_after(t_restart),
                                       lambda x: not x[1].failsafe_active)
                        and controlling(t_restart), START_TIMEOUT, executor), \
            'control did not resume:\n' + procs[victim].log()
        a_ok, _ = _first(probe.cs_after(t_restart), lambda x: not x[1].failsafe_active)
        resumed = a_ok - t_restart
        if victim == 'controller':
            first = probe.cs_after(t_restart)[0]
            extra = (f' (first controller_state {first[0] - t_restart:.2f} s after the start, '
                     f'failsafe reason then: {first[1].failsafe_reason!r})')
        else:
            extra = ''
        print(f'{victim} restarted: control resumed {resumed:.2f} s after the restart '
              f'(process start-up and discovery){extra}', file=sys.stderr)
        # The probe too sees the state and the commands again (its discovery may lag).
        assert wait_for(lambda: len(probe.state) > n_state and len(probe.cmd) > n_cmd
                        and probe.state[-1][0] > t_restart and probe.cmd[-1][0] > t_restart,
                        START_TIMEOUT, executor)
        # The recorder has matched the restarted node too.
        assert wait_for(lambda: all(_on_disk(bag).get(t, (0, 0.0))[1] > w_restart
                                    for t in TOPICS_OF[victim]), START_TIMEOUT, executor), \
            f'recorder: {_on_disk(bag)}'
        assert wait_for(lambda: time.monotonic() > t_restart + resumed + 1.5, 5.0, executor)
        t_end = time.monotonic()
    finally:
        codes = {n: p.stop() for n, p in procs.items() if n != 'recorder'}
        if 'recorder' in procs:
            codes['recorder'] = procs['recorder'].stop(signal.SIGINT)
    # -- the bag -------------------------------------------------------------------------------
    assert (bag / 'metadata.yaml').is_file()
    rec = _read_bag(bag)
    w_fault = (w_kill, w_restart + resumed)        # outage of the victim in bag (system) time
    others, checked = {}, {}
    probe_streams = {'/state': probe.state, '/depth_setpoint': probe.sp,
                     '/delta_s_cmd': probe.cmd, '/controller_state': probe.cs}
    for topic in BAG_TOPICS:
        assert rec.get(topic), f'{topic} missing from the bag'
        # The publishers' stamps (system clock): what the node did, whatever the delivery.
        times = sorted(stamp_to_sec(m.header.stamp) for _, m in rec[topic])
        assert times[0] < w_kill and times[-1] > w_fault[1], topic
        gaps = _gaps(times, *w_fault)
        longest = max((b - a for a, b in gaps), default=0.0)
        if topic in TOPICS_OF[victim]:
            down = w_restart - w_kill
            assert longest >= down, (topic, longest, down)
            up = times[-1] - times[0] - longest
        else:
            if topic != '/diagnostics':          # 2 Hz: its gaps are 0.5 s
                assert longest < MAX_GAP, (topic, longest)
                others[topic] = longest
            up = times[-1] - times[0]
        if topic == '/diagnostics':
            continue
        assert len(set(times)) == len(times), f'{topic}: duplicates in the bag'
        assert len(times) >= 0.5 * 50 * up, (topic, len(times), up)   # gross loss only
        # Intact: every message the probe got while both it and the recorder were matched is
        # in the bag. A restarted node is a new writer, which the recorder may match a little
        # after the probe (discovery): that check resumes with the recorder's first message.
        rematched = min((t for t in times if t > w_kill), default=w_kill)
        seen = {t for a, t in ((a, stamp_to_sec(m.header.stamp)) for a, m in
                               probe_streams[topic]) if t_recording <= a <= t_end - 0.3
                and (t <= w_kill - MARGIN or t >= rematched)}
        missing = seen - set(times)
        assert not missing, f'{topic}: {len(missing)} of {len(seen)} not in the bag'
        checked[topic] = len(seen)
    in_outage = [m for _, m in rec['/controller_state']
                 if w_kill + TIMEOUT + 0.1 < stamp_to_sec(m.header.stamp) < w_restart]
    if victim == 'controller':
        assert not in_outage
    else:
        assert len(in_outage) >= 0.5 * 50 * (w_restart - w_kill - TIMEOUT - 0.1)
        assert all(m.failsafe_active and m.delta_s == SAFE for m in in_outage)
    print('bag: ' + ', '.join(f'{t} {len(v)}' for t, v in sorted(rec.items()))
          + '; found in it all the probe saw: '
          + ', '.join(f'{t} {n}' for t, n in sorted(checked.items()))
          + '; largest gap of the other streams across the fault: '
          + ', '.join(f'{t} {g * 1e3:.0f} ms' for t, g in sorted(others.items())),
          file=sys.stderr)

    logs = {n: p.log() for n, p in procs.items()}
    assert codes['recorder'] == 0, logs['recorder']
    for n in NODES:
        if codes[n] == 1 and SHUTDOWN_RACE in logs[n].rsplit('Traceback', 1)[-1]:
            warnings.warn(f'{n}: SIGTERM met a callback publishing (known shutdown race of the '
                          f"nodes' main, not a fault-handling failure): exit 1")
            continue
        assert codes[n] in (0, -signal.SIGTERM), (n, codes[n], logs[n])
        assert 'Traceback' not in logs[n], logs[n]

"""Network fault: the link between the plant's host and the controller's host is cut for 2 s.

Two hosts on this machine: network namespaces joined by a veth pair, with addresses only
inside the namespaces and a multicast route (224.0.0.0/4) in each, as /work/shared/ROS2_ENV.md
describes. ``plant_sim`` runs in one (``ip netns exec``), ``depth_controller`` and ``setpoint``
in the other, wall-clock mode, config/autopilot.yaml as shipped. DDS discovery has to cross
the veth, so the range is SUBNET: with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` a publisher
in one namespace and a subscriber in the other never match (checked by hand on this machine).
Nothing goes through shared memory between the two: Fast DDS derives the host part of its
GUIDs from the interfaces' addresses, which differ, so the veth is the only path; the test
checks that the cut really stops the traffic both ways.

Observers are probe processes started with ``ip netns exec`` (the test process lives in the
root namespace and sees neither host): one beside the controller subscribing
``controller_state`` and ``state``, one beside the plant subscribing ``delta_s_cmd`` and
``state``. They
print one JSON line per message: its stamp, its publish time (DDS source timestamp) and
reception time (the middleware's, not the probe's callback), both on the system clock that
the stamps and the test use, and the arrival in the callback on CLOCK_MONOTONIC, which network
namespaces share with the test process (for waiting and windows). Times are measured on the
publish and reception timestamps, so that a probe slowed down by the machine's load does not
count.

The cut is ``ip link set <plant's veth> down``: both ends lose the carrier. Taking an
interface down also deletes the routes through it (the multicast route included) and
``ip link set up`` brings back only the kernel's subnet route, so the restore re-adds the
multicast route, as the host's network configuration would.

Checked: within ``watchdog.timeout`` + one control period + MARGIN of the last state that got
through (and of issuing the cut, plus the ``ip`` command's own few ms), the controller
publishes the safe command (``failsafe_active``, reason "state older than ...",
``delta_s`` = ``failsafe.delta_s``) and holds it at 50 Hz for the rest of the cut (counted by
its stamps); after the restore control resumes by itself (controller_state with
``failsafe_active`` False, steadily). The times cut -> failsafe and restore -> resumed are
printed. Restore -> resumed was 0.04-0.3 s, or about 1.1 s when the kernel's link watch
(which batches carrier-up events once a second) reports the carrier late.

What this shows about the design: during the cut the plant receives nothing, so it keeps
integrating the last command that got through before the cut (ZOH, checked exactly); the
controller's safe command never reaches it. After the restore most of what was sent during
the cut arrives in a burst within a few tens of ms (measured: 40-100 commands at the plant,
as many states at the controller: the reliable writers re-send what their keep-last-100
history (CONTROL_QOS) still holds, i.e. up to 2 s at 50 Hz), before the fresh messages.
The controller's watchdog judges freshness by arrival time, so those stale states count as
fresh: the first resumed step has used a state from 1 ms up to 1.9 s old (printed: "age of
the state used by the first resumed steps").
Neither is asserted (the design, not a regression); both are reported. A real vehicle needs
an actuator-side command timeout for this fault, and the controller a stamp-age check.

MARGIN (0.05 s): the lateness of the controller's timer and its publish call, as in
test_process_faults.py; when the machine ran the controller's deciding tick late (its stamp
minus the previous step's, minus one period), that lateness is added and printed; the
controller's median step interval before the cut is at most 1.5 periods (so the allowance
cannot hide a loop slow by design). The subnet is drawn per run: Fast DDS derives its
host id from the interface addresses, and two runs side by side (two sessions on this machine)
with the same addresses and domain id could take each other's shared-memory ports.
Run time about 15 s. The namespaces (unique names per run) are deleted by the fixture's
finalizer, after every process started in them has been stopped, even when the test fails.
"""

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time

from ament_index_python.packages import get_package_prefix
import numpy as np
import pytest
from ros_helpers import AUTOPILOT_YAML, params_args, wait_for

from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
from auv_depth_control.parameters.schema import load_yaml_params
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.simulator import DepthPlanePlant

_CTRL = load_yaml_params([AUTOPILOT_YAML], 'depth_controller', CONTROLLER_PARAMS)
# The exact ZOH check during the cut needs the ideal actuator and no actuator-side command
# timeout (the shipped defaults since issue 10 are a real stern plane's: with them the plant
# applies actuator.failsafe_command 0.5 s into the cut; test_actuator.py covers that).
IDEAL_HOLD = ('plant_sim:actuator.limit:=0.0', 'plant_sim:actuator.rate_limit:=0.0',
              'plant_sim:actuator.time_constant:=0.0', 'plant_sim:actuator.command_timeout:=0.0')
TIMEOUT = _CTRL['watchdog.timeout']          # 0.5 s
SAFE = _CTRL['failsafe.delta_s']             # 0.0 rad
PERIOD = 1.0 / _CTRL['rate_hz']              # 0.02 s
MARGIN = 0.05                                # s, see the module docstring
CUT = 2.0                                    # s the link stays down
START_TIMEOUT = 45.0                         # s for start-up and discovery across the veth
STEADY = 25                                  # messages (0.5 s) that must agree after a change
# exists only inside the two namespaces; differs between runs (see the module docstring)
SUBNET = f'10.{200 + os.getpid() % 50}.{os.getpid() // 50 % 250}.'

# On the workers with the other tests: every wait is on a condition with a timeout that only
# catches a hang, and the detection bound is judged on the controller's stamps with its
# lateness at the deciding tick allowed, its median step interval before the cut at most 1.5
# periods (see the module docstring); the times are printed.

PROBE = r"""
import json, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from auv_interfaces.msg import ControllerState, DepthPlaneState, SternPlaneCommand
from auv_depth_control.runtime import CONTROL_QOS

TYPES = {'controller_state': ControllerState, 'state': DepthPlaneState,
         'delta_s_cmd': SternPlaneCommand}


def emit(topic, m, info):
    rec = {'topic': topic, 't': time.monotonic(),
           'stamp': m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
           'src': info['source_timestamp'] * 1e-9, 'recv': info['received_timestamp'] * 1e-9}
    if topic == 'controller_state':
        rec.update(failsafe=m.failsafe_active, reason=m.failsafe_reason, delta_s=m.delta_s,
                   depth=m.depth)
    elif topic == 'state':
        rec.update(depth=m.depth, depth_rate=m.depth_rate, pitch=m.pitch,
                   pitch_rate=m.pitch_rate)
    elif topic == 'delta_s_cmd':
        rec.update(delta_s=m.delta_s)
    print(json.dumps(rec), flush=True)


rclpy.init()
node = rclpy.create_node('netns_probe_' + sys.argv[1])
for topic in sys.argv[2:]:
    node.create_subscription(TYPES[topic], topic, lambda m, i, t=topic: emit(t, m, i),
                             CONTROL_QOS)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def held_command(states):
    """(command, largest residual): the one stern-plane command that, held, carries each state
    sample to the next through the configured plant's integration steps (least squares; the
    plant is linear in the command)."""
    p = load_yaml_params([AUTOPILOT_YAML], 'plant_sim', PLANT_PARAMS)
    substeps = int(round(p['sim.rate_hz'] / p['sim.publish_rate_hz']))
    plant = DepthPlanePlant(plant_from_params(p)[0], 1.0 / p['sim.rate_hz'])
    keys = ('depth', 'depth_rate', 'pitch', 'pitch_rate')

    def predict(prev, u):
        plant.reset((prev['pitch_rate'], prev['depth'], prev['pitch']))
        for _ in range(substeps):
            plant.step(u)
        m = plant.measure()
        return np.array([getattr(m, k) for k in keys])

    free, gain, nxt = [], [], []
    for prev, n in zip(states, states[1:]):
        f = predict(prev, 0.0)
        free.append(f)
        gain.append(predict(prev, 1.0) - f)
        nxt.append([n[k] for k in keys])
    free, gain, nxt = (np.array(v).ravel() for v in (free, gain, nxt))
    u = float(np.dot(gain, nxt - free) / np.dot(gain, gain))
    return u, float(np.max(np.abs(nxt - free - gain * u)))


def executable(package, name):
    path = os.path.join(get_package_prefix(package), 'lib', package, name)
    assert os.access(path, os.X_OK), path
    return path


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=10)


class Probe:
    """A probe process's JSON lines, parsed by a reader thread: {topic: [record, ...]}."""

    def __init__(self, proc):
        self.proc = proc
        self.records = {}
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith('{'):
                rec = json.loads(line)
                self.records.setdefault(rec['topic'], []).append(rec)

    def get(self, topic, after=0.0, before=float('inf')):
        return [r for r in list(self.records.get(topic, ())) if after < r['t'] < before]


class TwoHosts:
    """Two network namespaces joined by a veth pair; processes started inside them."""

    def __init__(self, tag, log_dir):
        self.log_dir = log_dir
        self.ns = {'plant': f'auvnf_{tag}_p', 'ctrl': f'auvnf_{tag}_c'}
        self.dev = {'plant': f'anf{tag}p', 'ctrl': f'anf{tag}c'}   # <= 15 characters
        self.addr = {'plant': SUBNET + '1', 'ctrl': SUBNET + '2'}
        self.procs = []

    def create(self):
        r = _ip('netns', 'add', self.ns['plant'], check=False)
        if r.returncode != 0:
            pytest.skip(f'ip netns is not permitted here: {r.stderr.strip()}')
        _ip('netns', 'add', self.ns['ctrl'])
        _ip('link', 'add', self.dev['plant'], 'type', 'veth', 'peer', 'name', self.dev['ctrl'])
        for host in ('plant', 'ctrl'):
            ns, dev = self.ns[host], self.dev[host]
            _ip('link', 'set', dev, 'netns', ns)
            _ip('-n', ns, 'addr', 'add', self.addr[host] + '/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'link', 'set', dev, 'up')
            self.add_multicast_route(host)

    def add_multicast_route(self, host):
        _ip('-n', self.ns[host], 'route', 'replace', '224.0.0.0/4', 'dev', self.dev[host])

    def spawn(self, host, name, cmd, env, pipe=False):
        log = open(self.log_dir / f'{name}.log', 'w')
        proc = subprocess.Popen(['ip', 'netns', 'exec', self.ns[host]] + cmd, env=env,
                                stdout=subprocess.PIPE if pipe else log,
                                stderr=log if pipe else subprocess.STDOUT, text=True)
        log.close()
        proc.name = name
        self.procs.append(proc)
        return proc

    def log(self, name):
        return (self.log_dir / f'{name}.log').read_text()

    def stop_all(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return {p.name: p.returncode for p in self.procs}

    def destroy(self):
        self.stop_all()
        for host in ('plant', 'ctrl'):
            _ip('-n', self.ns[host], 'link', 'del', self.dev[host], check=False)
            _ip('netns', 'del', self.ns[host], check=False)


_runs = itertools.count()


@pytest.fixture
def two_hosts(tmp_path):
    if os.geteuid() != 0:
        pytest.skip('ip netns needs root')
    try:
        _ip('-V')
    except FileNotFoundError:
        pytest.skip('no ip command (iproute2)')
    hosts = TwoHosts(f'{os.getpid() % 100000}{next(_runs)}', tmp_path)
    try:
        hosts.create()
        yield hosts
    finally:
        hosts.destroy()
    left = _ip('netns', 'list').stdout
    assert hosts.ns['plant'] not in left and hosts.ns['ctrl'] not in left, left


# One rerun: DDS discovery across the veth took 2.7 to 21 s here depending on load, and a run
# whose discovery never completes says nothing about the fault behaviour. Every assertion
# still applies to the rerun.
@pytest.mark.flaky(reruns=1)
def test_link_cut_gives_failsafe_then_control_resumes(two_hosts, domain_id):
    """Cut the veth for 2 s: safe command within the watchdog timeout; restore it: control
    resumes by itself."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               PYTHONUNBUFFERED='1')
    args = params_args(AUTOPILOT_YAML, overrides=IDEAL_HOLD)
    h = two_hosts
    h.spawn('plant', 'plant_sim', [executable('auv_plant_sim', 'plant_sim')] + args, env)
    # No delta_s rate limit on the controller: the failsafe command is then reached in one
    # period, and the test times detection alone (the rate-limited approach is tested apart).
    h.spawn('ctrl', 'depth_controller',
            [executable('auv_depth_control', 'depth_controller')] + args
            + ['-p', 'delta_rate_limit:=0.0'], env)
    h.spawn('ctrl', 'setpoint', [executable('auv_depth_control', 'setpoint')] + args, env)
    at_ctrl = Probe(h.spawn('ctrl', 'probe_ctrl',
                            [sys.executable, '-c', PROBE, 'ctrl', 'controller_state', 'state'],
                            env, pipe=True))
    at_plant = Probe(h.spawn('plant', 'probe_plant',
                             [sys.executable, '-c', PROBE, 'plant', 'delta_s_cmd', 'state'], env,
                             pipe=True))

    def controlling(since=0.0):
        cs = at_ctrl.get('controller_state', since)
        return len(cs) >= STEADY and not any(r['failsafe'] for r in cs[-STEADY:])

    t0 = time.monotonic()
    assert wait_for(lambda: controlling() and at_plant.get('delta_s_cmd', time.monotonic() - 0.2),
                    START_TIMEOUT), \
        'control across the veth never started:\n' + h.log('depth_controller')
    started = time.monotonic() - t0
    t_ok = time.monotonic()
    assert wait_for(lambda: len(at_ctrl.get('controller_state', t_ok)) >= 50, 5.0)

    # -- cut ---------------------------------------------------------------------------------
    t_cut, w_cut = time.monotonic(), time.time()
    _ip('-n', h.ns['plant'], 'link', 'set', h.dev['plant'], 'down')
    t_cut_done = time.monotonic()
    assert wait_for(lambda: any(r['failsafe'] for r in at_ctrl.get('controller_state', t_cut)),
                    TIMEOUT + 3.0), 'no failsafe after the cut'
    fs = next(r for r in at_ctrl.get('controller_state', t_cut) if r['failsafe'])
    last_state = at_ctrl.get('state', before=fs['t'])[-1]
    # Publish time of the failsafe (DDS source timestamp), from the reception of the last
    # state that got through (at the probe beside the controller) and from issuing the cut.
    data_to_fs = fs['src'] - last_state['recv']
    cut_to_fs = fs['src'] - w_cut
    # The controller's lateness at the deciding tick is allowed on top (see the module doc).
    cs_all = at_ctrl.get('controller_state')
    i_fs = next(i for i, r in enumerate(cs_all) if r is fs)
    prev = cs_all[i_fs - 1]
    stall = max(0.0, fs['stamp'] - prev['stamp'] - PERIOD)
    before = sorted(r['stamp'] for r in cs_all[max(0, i_fs - STEADY - 1):i_fs])
    steps = sorted(b - a for a, b in zip(before, before[1:]))
    assert steps[len(steps) // 2] <= 1.5 * PERIOD, steps   # the loop at its rate
    assert 'state' in fs['reason'], fs['reason']
    assert fs['delta_s'] == SAFE
    assert TIMEOUT - PERIOD <= data_to_fs, data_to_fs
    assert data_to_fs <= TIMEOUT + PERIOD + MARGIN + stall, (data_to_fs, stall)
    assert cut_to_fs <= TIMEOUT + PERIOD + MARGIN + stall + (t_cut_done - t_cut), cut_to_fs
    assert wait_for(lambda: time.monotonic() >= t_cut + CUT, CUT + 1.0)
    t_restore, w_restore = time.monotonic(), time.time()
    # The controller held the safe command at 50 Hz (at least half of it on a loaded machine)
    # for the rest of the cut, counted by its stamps once the probe has caught up.
    assert wait_for(lambda: at_ctrl.get('controller_state')[-1]['stamp'] >= w_restore, 5.0)
    during = [r for r in at_ctrl.get('controller_state')
              if fs['stamp'] <= r['stamp'] <= w_restore]
    assert len(during) >= 0.5 * (w_restore - fs['stamp']) / PERIOD, len(during)
    assert all(r['failsafe'] and r['delta_s'] == SAFE for r in during)
    # The cut is real both ways: no state at the controller, no command at the plant.
    assert not at_ctrl.get('state', t_cut_done + MARGIN, t_restore)
    assert not at_plant.get('delta_s_cmd', t_cut_done + MARGIN, t_restore)
    # The plant keeps integrating one command held (exact ZOH, 1e-9): one of the last the
    # controller sent before the cut (which one got through before the link went down is a
    # race), never the safe command.
    plant_states = at_plant.get('state', t_cut_done + MARGIN, t_restore)
    assert len(plant_states) >= 0.5 * CUT / PERIOD
    held, residual = held_command(plant_states)
    assert residual < 1e-9, residual
    sent = [r['delta_s'] for r in at_ctrl.get('controller_state', t_cut - 0.5, fs['t'])]
    assert any(abs(held - d) < 1e-9 for d in sent), (held, sent)

    # -- restore -----------------------------------------------------------------------------
    _ip('-n', h.ns['plant'], 'link', 'set', h.dev['plant'], 'up')
    h.add_multicast_route('plant')
    assert wait_for(lambda: any(not r['failsafe']
                                for r in at_ctrl.get('controller_state', t_restore))
                    and controlling(t_restore), 20.0), \
        'control did not resume after the restore:\n' + h.log('depth_controller')
    ok = next(r for r in at_ctrl.get('controller_state', t_restore) if not r['failsafe'])
    restore_to_ok = ok['src'] - w_restore
    first_state = at_ctrl.get('state', t_restore)[0]
    restore_to_state = first_state['recv'] - w_restore
    assert wait_for(lambda: at_plant.get('delta_s_cmd', ok['t']), 5.0), 'no command at the plant'
    after = at_plant.get('delta_s_cmd', t_restore)
    stale = [r for r in after if r['stamp'] < w_restore]
    # Age of the state each resumed control step used (its depth identifies the sample).
    stamp_of = {r['depth']: r['stamp'] for r in at_ctrl.get('state')}
    resumed = [r for r in at_ctrl.get('controller_state', t_restore) if not r['failsafe']]
    ages = [r['stamp'] - stamp_of[r['depth']] for r in resumed[:STEADY] if r['depth'] in stamp_of]
    stale_states = [r for r in at_ctrl.get('state', t_restore) if r['stamp'] < w_restore]
    burst = (stale[-1]['recv'] - stale[0]['recv']) if stale else 0.0
    print(f'network cut: discovery across the veth and first control {started:.2f} s; '
          f'cut -> safe command {cut_to_fs * 1e3:.0f} ms after `ip link set down` was issued '
          f'(it took {(t_cut_done - t_cut) * 1e3:.0f} ms), {data_to_fs * 1e3:.0f} ms after '
          f'the last state that got through (bound {(TIMEOUT + PERIOD + MARGIN) * 1e3:.0f} ms '
          f"+ the controller's lateness at that tick, {stall * 1e3:.0f} ms); "
          f'restore -> first state at the '
          f'controller {restore_to_state * 1e3:.0f} ms, -> control resumed (published) '
          f'{restore_to_ok * 1e3:.0f} ms. Plant side: held delta_s = {held:.6f} '
          f'for the whole cut (the safe command never reached it; {len(plant_states)} states '
          f'integrated with it held); after the restore '
          f'{len(stale)} stale commands (sent during the cut; '
          f'{sum(r["delta_s"] == SAFE for r in stale)} of them the safe command) arrived in '
          f'{burst * 1e3:.0f} ms before the fresh ones. Controller side: {len(stale_states)} '
          f'stale states arrived after the restore; '
          f'age of the state used by the first resumed steps: '
          f'{", ".join(f"{a * 1e3:.0f}" for a in ages[:5])} ms', file=sys.stderr)

    codes = h.stop_all()
    for name in ('plant_sim', 'depth_controller', 'setpoint'):
        log = h.log(name)
        if codes[name] == 1 and "publisher's context is invalid" in log:
            continue   # the known SIGTERM shutdown race of the nodes' main (see the report)
        assert codes[name] in (0, -signal.SIGTERM), (name, codes[name], log)

#!/usr/bin/env python3
"""Benchmark: the autopilot nodes over DDS under load (real rclpy, Fast DDS, wall clock).

Three benchmarks (``--mode``), not tests: each prints tables and can write ``--json``.

``load`` (default): ``--vehicles`` vehicles (10), each in its own namespace ``/auvK`` on this
machine, the three nodes of config/autopilot.yaml (50 Hz control, plant integrating at 100 Hz
and publishing at 50 Hz) for ``--duration`` s (60) after all of them control. The setpoint is
the config's sinusoid profile (10 +- 5 m, 60 s), so every vehicle keeps manoeuvring.

  Layout (``--layout``): ``vehicle`` (default) runs one process per vehicle, its plant,
  controller and setpoint on one executor (``compose`` of auv_plant_sim); ``node`` runs the three
  executables of each vehicle as separate processes (3 x N). One process per vehicle is the
  default because this machine has 2 CPUs: 30 Python processes cost 30 interpreters
  (~100-140 MB RSS each), 30 DDS participants (discovery traffic grows with the square of
  their number) and 30 runnable processes contending for 2 cores, while what is measured is
  the control loop; inside one vehicle the nodes still talk over DDS (same participant,
  intra-process delivery is not enabled in rclpy). ``--layout node`` measures the other
  choice: run both and compare.

``fast``: one vehicle, three processes (the executables), wall clock, control at 100 Hz
(``depth_controller:rate_hz:=100.0``) and the plant publishing at 100 Hz
(``plant_sim:sim.publish_rate_hz:=100.0``, integrating at its 100 Hz) for ``--duration`` s.
Targets from the issue: state-to-command latency p99 <= 2 ms, controller period jitter
p99 <= 1 ms. ``--trigger event`` passes ``depth_controller:trigger:=event`` (a step on each
state's arrival), for a controller that has that trigger.

``lockstep``: the three executables in simulation-time lockstep (config/sim_lockstep.yaml
overlay, 50 Hz control, ``plant_sim:sim.duration:=120.0`` (``--sim-duration``),
``sim.wait_for_subscribers:=2``: the controller and the probe take the state; the probe takes
nothing else, in particular not /clock, see LockstepProbe). Wall time from the first state to
the last (reception times), the real-time factor = simulated s / wall s, and the same without
the steps that stalled on the plant's 1 s lockstep timeout. Target: >= 20x. ``--breakdown``
also times each hop of a step from the DDS source timestamps (publish times).

How it is measured (a probe node in this process; reception times are the middleware's
``received_timestamp`` of each message, system clock, so the probe's own executor delays do
not count; the nodes' stamps are their system clock too):

- missed control cycles: gaps between consecutive controller_state stamps longer than 1.5
  periods, each counting round(gap / period) - 1 missed cycles. A callback that is only late
  (by less than a period) also makes such a gap, and the next one comes early, on schedule
  (rcl timers keep their phase and skip only the periods they missed entirely), so "lost"
  counts the cycles that did not run at all: window / period - controller_state messages,
  cross-checked against the controller's own step counter in /diagnostics ("lost (diag)").
- period jitter: |difference of consecutive controller_state stamps - period| (the stamp is
  taken at the start of the timer callback), p99 and max over the cycles that were not missed.
- state-to-command latency: reception time of each delta_s_cmd minus the stamp of the state
  sample its control step used (identified through the measured depth, which controller_state
  carries for the same stamp). It splits into the age of that state when the step ran
  (command stamp - state stamp: the wait for the controller's timer, which is not aligned with
  the plant's, plus the state's delivery) and compute + delivery of the command (reception -
  command stamp).
- CPU% (of one core) and RSS of every process from /proc/<pid>/stat (utime + stime) and
  /proc/<pid>/status (VmRSS), sampled each second over the window; the machine's total busy
  CPU from /proc/stat, so that the load of other work on the machine shows.

    python bench/bench_load.py                          # 10 vehicles, 60 s (~90 s)
    python bench/bench_load.py --duration 5 --vehicles 2    # smoke run (--smoke: the same)
    python bench/bench_load.py --layout node --json load_node.json
    python bench/bench_load.py --mode fast --duration 60
    python bench/bench_load.py --mode lockstep
"""

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from _common import machine_facts, print_facts, print_table, write_json
from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
import yaml

from auv_interfaces.msg import (
    ControllerState,
    DepthPlaneState,
    DepthSetpoint,
    SternPlaneCommand,
)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
AUTOPILOT_YAML = os.path.join(REPO, 'config', 'autopilot.yaml')
LOCKSTEP_YAML = os.path.join(REPO, 'config', 'sim_lockstep.yaml')
PROBE_QOS = QoSProfile(depth=200, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE)
TARGET_LATENCY_P99_MS = 2.0
TARGET_JITTER_P99_MS = 1.0
TARGET_RTF = 20.0
START_TIMEOUT = 180.0
WARMUP = 2.0   # s of steady control before the window opens
CLK_TCK = os.sysconf('SC_CLK_TCK')
PAGE_KB = os.sysconf('SC_PAGE_SIZE') // 1024


def exe(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def namespaced_params(path, out_dir, extra=None):
    """A copy of a parameter file whose node keys match in any namespace (``/**/plant_sim``):
    a plain ``plant_sim:`` key matches only the node ``/plant_sim`` (see the report)."""
    with open(path) as f:
        doc = yaml.safe_load(f)
    for node, values in (extra or {}).items():
        doc.setdefault(node, {}).setdefault('ros__parameters', {}).update(values)
    out = os.path.join(out_dir, 'ns_' + os.path.basename(path))
    with open(out, 'w') as f:
        yaml.safe_dump({('/**/' + k if not k.startswith('/') else k): v for k, v in doc.items()},
                       f)
    return out


# -- processes and their CPU / memory ----------------------------------------------------------
class Proc:
    def __init__(self, label, cmd, env, log_dir):
        self.label = label
        self.log_path = os.path.join(log_dir, label.replace('/', '_') + '.log')
        with open(self.log_path, 'w') as log:
            self.popen = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        self.pid = self.popen.pid
        self.samples = []            # (monotonic, cpu ticks, rss kB)

    def sample(self):
        t = time.monotonic()
        try:
            with open(f'/proc/{self.pid}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
            ticks = int(fields[11]) + int(fields[12])      # utime, stime
            with open(f'/proc/{self.pid}/statm') as f:
                rss = int(f.read().split()[1]) * PAGE_KB
        except (OSError, IndexError, ValueError):
            return
        self.samples.append((t, ticks, rss))

    def usage(self, t0, t1):
        s = [x for x in self.samples if t0 <= x[0] <= t1]
        if len(s) < 2:
            return {'cpu_pct': None, 'cpu_pct_max_1s': None, 'rss_mb': None,
                    'rss_mb_max': None}
        t, ticks, rss = (np.array(v, dtype=float) for v in zip(*s))
        # the busiest second: over sample pairs >= 0.9 s apart (ticks are 10 ms quanta)
        rates = [(ticks[j] - ticks[i]) / CLK_TCK / (t[j] - t[i]) * 100.0
                 for i in range(len(t)) for j in (int(np.searchsorted(t, t[i] + 0.9)),)
                 if j < len(t)] or [0.0]
        return {'cpu_pct': float((ticks[-1] - ticks[0]) / CLK_TCK / (t[-1] - t[0]) * 100.0),
                'cpu_pct_max_1s': float(max(rates)), 'rss_mb': float(rss.mean() / 1024),
                'rss_mb_max': float(rss.max() / 1024)}

    def stop(self):
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
        try:
            self.popen.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
        return self.popen.returncode

    def log(self):
        with open(self.log_path) as f:
            return f.read()


class MachineCpu:
    """Busy CPU of the whole machine (all processes), % of one core, from /proc/stat."""

    def __init__(self):
        self.samples = []

    def sample(self):
        with open('/proc/stat') as f:
            v = [int(x) for x in f.readline().split()[1:]]
        idle = v[3] + v[4]
        self.samples.append((time.monotonic(), sum(v[:8]) - idle, sum(v[:8])))

    def busy_pct(self, t0, t1):
        s = [x for x in self.samples if t0 <= x[0] <= t1]
        if len(s) < 2:
            return None
        busy, total = s[-1][1] - s[0][1], s[-1][2] - s[0][2]
        return 100.0 * os.cpu_count() * busy / total if total else None


# -- the probe ---------------------------------------------------------------------------------
def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Probe(Node):
    """Per vehicle namespace: state (recv, stamp, depth), controller_state (recv, stamp,
    depth, failsafe), delta_s_cmd (recv, stamp); /diagnostics steps per controller."""

    def __init__(self, namespaces, topics=('state', 'controller_state', 'delta_s_cmd')):
        super().__init__('load_probe')
        self.data = {ns: {'state': [], 'controller_state': [], 'delta_s_cmd': []}
                     for ns in namespaces}
        self.diag = {}                   # controller fqn -> [(recv, steps)]
        for ns in namespaces:
            d = self.data[ns]
            p = '' if ns == '/' else ns
            if 'state' in topics:
                self.create_subscription(
                    DepthPlaneState, f'{p}/state',
                    lambda m, i, s=d['state']: s.append(
                        (i['received_timestamp'], _ns(m.header.stamp), m.depth)), PROBE_QOS)
            if 'controller_state' in topics:
                self.create_subscription(
                    ControllerState, f'{p}/controller_state',
                    lambda m, i, s=d['controller_state']: s.append(
                        (i['received_timestamp'], _ns(m.header.stamp), m.depth,
                         m.failsafe_active)), PROBE_QOS)
            if 'delta_s_cmd' in topics:
                self.create_subscription(
                    SternPlaneCommand, f'{p}/delta_s_cmd',
                    lambda m, i, s=d['delta_s_cmd']: s.append(
                        (i['received_timestamp'], _ns(m.header.stamp))), PROBE_QOS)
        if 'controller_state' in topics:
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)

    def _on_diag(self, msg, info):
        for st in msg.status:
            steps = next((kv.value for kv in st.values if kv.key == 'steps'), None)
            if steps is not None:
                self.diag.setdefault(st.name.split(':')[0], []).append(
                    (info['received_timestamp'], int(steps)))

    def controlling(self, ns, since_ns, n=50):
        cs = self.data[ns]['controller_state']
        recent = [c for c in cs[-n:] if c[0] > since_ns]
        return len(recent) >= n and not any(c[3] for c in recent)


def spin_until(executor, cond, timeout, every=None, period=1.0):
    """Spin until ``cond()`` or timeout (s, steady clock); call ``every()`` each ``period``."""
    deadline = time.monotonic() + timeout
    nxt = time.monotonic()
    while not cond():
        now = time.monotonic()
        if now > deadline:
            return False
        if every is not None and now >= nxt:
            every()
            nxt = now + period
        executor.spin_once(timeout_sec=0.05)
    return True


def _pct(a, q):
    return float(np.percentile(a, q)) if len(a) else None


def analyse(d, diag, rate, w0, w1):
    """Control-cycle and latency figures of one vehicle over the window [w0, w1] (ns)."""
    period = 1e9 / rate
    cs = sorted(c for c in d['controller_state'] if w0 <= c[1] <= w1)
    stamps = np.array([c[1] for c in cs], dtype=float)
    diffs = np.diff(stamps)
    gaps = diffs[diffs > 1.5 * period]
    missed = int(sum(round(g / period) - 1 for g in gaps))
    ok = diffs[diffs <= 1.5 * period]
    jitter = np.abs(ok - period) / 1e6
    depth_stamp = {s[2]: s[1] for s in d['state']}
    cs_depth = {c[1]: c[2] for c in d['controller_state']}
    e2e, age, comp, unmatched = [], [], [], 0
    for recv, stamp in d['delta_s_cmd']:
        if not w0 <= stamp <= w1:
            continue
        s = depth_stamp.get(cs_depth.get(stamp))
        if s is None:
            unmatched += 1
            continue
        e2e.append((recv - s) / 1e6)
        age.append((stamp - s) / 1e6)
        comp.append((recv - stamp) / 1e6)
    expected = (w1 - w0) / period
    out = {
        'cycles_expected': expected, 'cycles_seen': len(cs), 'missed_cycles': missed,
        'lost_cycles': max(0, int(round(expected - len(cs)))),
        'gaps': int(len(gaps)), 'max_gap_ms': float(diffs.max() / 1e6) if len(diffs) else None,
        'failsafe_steps': int(sum(c[3] for c in cs)),
        'jitter_p50_ms': _pct(jitter, 50), 'jitter_p99_ms': _pct(jitter, 99),
        'jitter_max_ms': float(jitter.max()) if len(jitter) else None,
        'latency_p50_ms': _pct(e2e, 50), 'latency_p99_ms': _pct(e2e, 99),
        'latency_max_ms': max(e2e) if e2e else None,
        'state_age_p50_ms': _pct(age, 50), 'state_age_p99_ms': _pct(age, 99),
        'cmd_delivery_p50_ms': _pct(comp, 50), 'cmd_delivery_p99_ms': _pct(comp, 99),
        'cmd_delivery_max_ms': max(comp) if comp else None,
        'commands_matched': len(e2e), 'commands_unmatched': unmatched,
    }
    steps = [s for s in diag if w0 <= s[0] <= w1]
    if len(steps) >= 2:
        dt = (steps[-1][0] - steps[0][0]) / 1e9
        out['diag_steps_per_s'] = (steps[-1][1] - steps[0][1]) / dt
        out['diag_missed_cycles'] = max(0.0, rate * dt - (steps[-1][1] - steps[0][1]))
    return out


# -- runs --------------------------------------------------------------------------------------
def _env():
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env


def start_vehicles(a, tmp, env):
    procs, namespaces = [], []
    if a.mode == 'fast':
        namespaces = ['/']
        args = ['--ros-args', '--params-file', AUTOPILOT_YAML,
                '-p', f'depth_controller:rate_hz:={a.rate:.1f}',
                '-p', f'plant_sim:sim.publish_rate_hz:={a.rate:.1f}',
                '-p', f'plant_sim:sim.rate_hz:={max(a.rate, 100.0):.1f}',
                '-p', f'depth_controller:trigger:={a.trigger}']
        for pkg, name in (('auv_plant_sim', 'plant_sim'), ('auv_depth_control', 'setpoint'),
                          ('auv_depth_control', 'depth_controller')):
            procs.append(Proc(name, [exe(pkg, name)] + args, env, tmp))
        return procs, namespaces
    params = namespaced_params(AUTOPILOT_YAML, tmp, {'setpoint': {'profile': 'sinusoid'}})
    for k in range(1, a.vehicles + 1):
        ns = f'/auv{k}'
        namespaces.append(ns)
        if a.layout == 'vehicle':
            procs.append(Proc(ns, [exe('auv_plant_sim', 'compose'), '--nodes', 'plant',
                                   'controller', 'setpoint', '--ros-args', '-r',
                                   f'__ns:={ns}', '--params-file', params], env, tmp))
        else:
            for pkg, name in (('auv_plant_sim', 'plant_sim'),
                              ('auv_depth_control', 'setpoint'),
                              ('auv_depth_control', 'depth_controller')):
                procs.append(Proc(f'{ns}/{name}', [exe(pkg, name), '--ros-args', '-r',
                                                   f'__ns:={ns}', '--params-file', params],
                                  env, tmp))
    return procs, namespaces


def run_control(a, facts):
    rate = a.rate if a.mode == 'fast' else 50.0
    env = _env()
    tmp = tempfile.mkdtemp(prefix='bench_load_')
    rclpy.init()
    machine = MachineCpu()
    me = Proc.__new__(Proc)                  # this process (the probe), sampled like the others
    me.label, me.pid, me.samples = 'probe (this process)', os.getpid(), []
    procs, namespaces = start_vehicles(a, tmp, env)
    probe = Probe(namespaces, topics=tuple(a.probe))
    # Not the nodes' EventsExecutor: in rclpy 7.1.6 it raises SystemError on callbacks that
    # take the MessageInfo, and the probe needs its reception and source timestamps.
    ex = SingleThreadedExecutor()
    ex.add_node(probe)

    def sample():
        machine.sample()
        me.sample()
        for p in procs:
            p.sample()

    t_start = time.monotonic()
    try:
        print(f'starting {len(procs)} processes ({a.layout if a.mode == "load" else "node"} '
              f'layout) for {len(namespaces)} vehicle(s); logs in {tmp} (removed after a '
              f'successful run unless --keep-logs)', file=sys.stderr)
        since = time.time_ns()
        ok = spin_until(ex, lambda: all(probe.controlling(ns, since) for ns in namespaces),
                        START_TIMEOUT, sample)
        if not ok:
            dead = [p.label for p in procs if p.popen.poll() is not None]
            raise RuntimeError(f'not all vehicles control after {START_TIMEOUT} s '
                               f'(exited: {dead}); logs in {tmp}')
        startup = time.monotonic() - t_start
        print(f'all controlling after {startup:.1f} s; warm-up {WARMUP} s, then '
              f'{a.duration} s measured', file=sys.stderr)
        t_w = time.monotonic() + WARMUP
        spin_until(ex, lambda: time.monotonic() >= t_w, WARMUP + 1, sample)
        m0, w0 = time.monotonic(), time.time_ns()
        sample()
        t_end = m0 + a.duration
        spin_until(ex, lambda: time.monotonic() >= t_end, a.duration + 5, sample)
        sample()
        m1, w1 = time.monotonic(), time.time_ns()
        # let in-flight messages of the window arrive
        t_drain = time.monotonic() + 0.5
        spin_until(ex, lambda: time.monotonic() >= t_drain, 1.0)
    finally:
        codes = {p.label: p.stop() for p in procs}
        ex.remove_node(probe)
        probe.destroy_node()
        rclpy.try_shutdown()
    bad = {k: c for k, c in codes.items() if c not in (0, -signal.SIGINT)}

    rows, vehicles = [], {}
    by_vehicle = {}
    for p in procs:
        ns = namespaces[0] if a.mode == 'fast' else '/' + p.label.strip('/').split('/')[0]
        by_vehicle.setdefault(ns, []).append(p)
    for ns in namespaces:
        fqn = ('' if ns == '/' else ns) + '/depth_controller'
        r = analyse(probe.data[ns], probe.diag.get(fqn, []), rate, w0, w1)
        use = {p.label: p.usage(m0, m1) for p in by_vehicle[ns]}
        r['processes'] = use
        r['cpu_pct'] = sum(u['cpu_pct'] or 0.0 for u in use.values())
        r['rss_mb'] = sum(u['rss_mb'] or 0.0 for u in use.values())
        vehicles[ns] = r
        rows.append([ns, r['cycles_seen'], r['missed_cycles'], r['lost_cycles'],
                     None if 'diag_missed_cycles' not in r else round(r['diag_missed_cycles']),
                     r['max_gap_ms'], r['jitter_p99_ms'], r['latency_p50_ms'],
                     r['latency_p99_ms'], r['state_age_p99_ms'], r['cmd_delivery_p50_ms'],
                     r['cmd_delivery_p99_ms'], r['cpu_pct'], r['rss_mb']])
    ours = sum(v['cpu_pct'] for v in vehicles.values())
    probe_use = me.usage(m0, m1)
    busy = machine.busy_pct(m0, m1)
    title = (f'{len(namespaces)} vehicle(s), {rate:g} Hz control, {a.duration:g} s window, '
             f'{a.layout if a.mode == "load" else "node"} layout')
    print_table(['vehicle', 'cycles', 'missed', 'lost', 'lost (diag)', 'max gap ms',
                 'jitter p99 ms',
                 'latency p50 ms', 'latency p99 ms', 'state age p99 ms', 'cmd p50 ms',
                 'cmd p99 ms', 'CPU %', 'RSS MB'], rows, title=title)
    prows = [[p.label] + [u[k] for k in ('cpu_pct', 'cpu_pct_max_1s', 'rss_mb', 'rss_mb_max')]
             for p in procs for u in [p.usage(m0, m1)]]
    keys = ('cpu_pct', 'cpu_pct_max_1s', 'rss_mb', 'rss_mb_max')
    prows.append([me.label] + [probe_use[k] for k in keys])
    print_table(['process', 'CPU % mean', 'CPU % max 1 s', 'RSS MB mean', 'RSS MB max'],
                prows, title='Processes (CPU % of one core)')
    lat99 = [v['latency_p99_ms'] for v in vehicles.values() if v['latency_p99_ms'] is not None]
    summary = {
        'vehicles': len(namespaces), 'rate_hz': rate, 'window_s': (w1 - w0) / 1e9,
        'startup_s': startup, 'cpu_pct_vehicles': ours, 'cpu_pct_probe': probe_use['cpu_pct'],
        'cpu_pct_machine': busy,
        # /proc/stat is tick-sampled: at low load it reads below the processes' own figures
        'cpu_pct_other': (None if busy is None
                          else max(0.0, busy - ours - (probe_use['cpu_pct'] or 0))),
        'missed_cycles_total': sum(v['missed_cycles'] for v in vehicles.values()),
        'lost_cycles_total': sum(v['lost_cycles'] for v in vehicles.values()),
        'cycles_total': sum(v['cycles_seen'] for v in vehicles.values()),
        'latency_p99_ms_worst': max(lat99) if lat99 else None,
        'jitter_p99_ms_worst': max((v['jitter_p99_ms'] or 0) for v in vehicles.values()),
        'rss_mb_total': sum(v['rss_mb'] for v in vehicles.values()),
        'exit_codes_not_clean': bad,
        'loadavg_1min_end': os.getloadavg()[0],
    }
    print(f"\nCPU (% of one core, {os.cpu_count()} cores = {100 * os.cpu_count()} %): vehicles "
          f"{ours:.0f} %, probe {probe_use['cpu_pct'] or 0:.0f} %, whole machine "
          f"{busy if busy is not None else float('nan'):.0f} % (others "
          f"{summary['cpu_pct_other'] if busy is not None else float('nan'):.0f} %); "
          f"RSS total {summary['rss_mb_total']:.0f} MB; missed cycles "
          f"{summary['missed_cycles_total']}, lost {summary['lost_cycles_total']}, of "
          f"{summary['cycles_total']} seen; start-up "
          f"{startup:.1f} s; load average at the end {summary['loadavg_1min_end']:.2f}")
    if bad:
        print(f'processes that did not exit cleanly on SIGINT: {bad}')
    result = {'facts': facts, 'settings': vars(a), 'summary': summary, 'vehicles': vehicles,
              'probe': probe_use, 'logs': tmp}
    if a.mode == 'fast':
        v = vehicles['/']
        checks = [('state-to-command latency p99', v['latency_p99_ms'], TARGET_LATENCY_P99_MS,
                   'ms'),
                  ('  of which command compute + delivery p99', v['cmd_delivery_p99_ms'],
                   TARGET_LATENCY_P99_MS, 'ms'),
                  ('controller period jitter p99', v['jitter_p99_ms'], TARGET_JITTER_P99_MS,
                   'ms')]
        print_table(['target', 'measured', 'limit', 'unit', 'met'],
                    [[n, m, lim, u, 'yes' if m is not None and m <= lim else 'NO']
                     for n, m, lim, u in checks], title='Targets (issue)')
        result['targets'] = {n.strip(): {'measured': m, 'limit': lim,
                                         'met': m is not None and m <= lim}
                             for n, m, lim, _ in checks}
    return result


class LockstepProbe(Node):
    """The lockstep run seen from the state topic (sim stamp -> reception time, DDS source
    timestamp). It is a state subscriber, counted in ``sim.wait_for_subscribers``, and no
    /clock subscriber: the plant starts once /clock has one subscriber, which must be the
    setpoint (see the report). With ``breakdown`` it also takes the publish times of
    depth_setpoint and delta_s_cmd, for the time of each hop."""

    def __init__(self, breakdown):
        super().__init__('lockstep_probe')
        self.recv, self.pub = [], {k: {} for k in ('state', 'setpoint', 'cmd')}
        self.create_subscription(DepthPlaneState, 'state', self._on_state, PROBE_QOS)
        if breakdown:
            for key, cls, topic in (('setpoint', DepthSetpoint, 'depth_setpoint'),
                                    ('cmd', SternPlaneCommand, 'delta_s_cmd')):
                self.create_subscription(
                    cls, topic, lambda m, i, d=self.pub[key]:
                    d.setdefault(_ns(m.header.stamp), i['source_timestamp']), PROBE_QOS)

    def _on_state(self, m, info):
        self.recv.append((info['received_timestamp'], _ns(m.header.stamp)))
        self.pub['state'].setdefault(_ns(m.header.stamp), info['source_timestamp'])

    def hops(self):
        p = self.pub
        ks = sorted(set(p['setpoint']) & set(p['state']) & set(p['cmd']))
        series = {   # the plant publishes /clock and then the state, back to back
            'state published -> setpoint published (via /clock)':
                [p['setpoint'][k] - p['state'][k] for k in ks],
            'setpoint published -> command published': [p['cmd'][k] - p['setpoint'][k]
                                                        for k in ks],
            'state published -> command published': [p['cmd'][k] - p['state'][k] for k in ks],
            'command published -> next state published': [p['state'][b] - p['cmd'][a]
                                                          for a, b in zip(ks, ks[1:])],
            'one step (state to state)': [p['state'][b] - p['state'][a]
                                          for a, b in zip(ks, ks[1:])],
        }
        return {k: {'median_us': _pct(v, 50) / 1e3, 'p90_us': _pct(v, 90) / 1e3,
                    'samples': len(v)} for k, v in series.items() if v}


def run_lockstep(a, facts):
    env = _env()
    tmp = tempfile.mkdtemp(prefix='bench_lockstep_')
    args = ['--ros-args', '--params-file', AUTOPILOT_YAML, '--params-file', LOCKSTEP_YAML,
            '-p', f'plant_sim:sim.duration:={a.sim_duration:.1f}',
            # the state subscribers: the controller and the probe
            '-p', 'plant_sim:sim.wait_for_subscribers:=2']
    rclpy.init()
    probe = LockstepProbe(a.breakdown)
    # Not the nodes' EventsExecutor: in rclpy 7.1.6 it raises SystemError on callbacks that
    # take the MessageInfo, and the probe needs its reception and source timestamps.
    ex = SingleThreadedExecutor()
    ex.add_node(probe)
    procs = []
    try:
        for pkg, name in (('auv_depth_control', 'setpoint'),
                          ('auv_depth_control', 'depth_controller'),
                          ('auv_plant_sim', 'plant_sim')):
            procs.append(Proc(name, [exe(pkg, name)] + args, env, tmp))
        plant = procs[-1]
        t0 = time.monotonic()
        for p in procs:
            p.sample()
        done = spin_until(ex, lambda: plant.popen.poll() is not None,
                          START_TIMEOUT + a.sim_duration, lambda: [p.sample() for p in procs])
        proc_wall = time.monotonic() - t0
        if not done:
            raise RuntimeError(f'the plant did not finish; logs in {tmp}')
        t_drain = time.monotonic() + 1.0
        spin_until(ex, lambda: time.monotonic() >= t_drain, 2.0)
    finally:
        codes = {p.label: p.stop() for p in procs}
        ex.remove_node(probe)
        probe.destroy_node()
        rclpy.try_shutdown()
    states = sorted(probe.recv)
    wall = (states[-1][0] - states[0][0]) / 1e9
    sim = (states[-1][1] - states[0][1]) / 1e9
    plant_log = procs[-1].log()
    held = plant_log.count('stepping with')     # lockstep timeouts: steps without a command
    use = {p.label: p.usage(t0, t0 + proc_wall) for p in procs}
    resent = len(states) - len({c[1] for c in states})   # re-sent after a 1 s timeout
    steps = np.diff([c[0] for c in states]) / 1e9
    stalled = float(steps[steps > 0.5].sum())
    stalls_at = [states[i][1] / 1e9 for i in np.nonzero(steps > 0.5)[0]]
    r = {'sim_s': sim, 'wall_s': wall, 'rtf': sim / wall, 'steps_per_s': len(states) / wall,
         'state_messages': len(states), 'resent': resent, 'stalled_s': stalled,
         'rtf_without_stalls': sim / (wall - stalled), 'stalls_at_sim_s': stalls_at,
         'lockstep_timeouts_logged': held,
         'plant_exit_code': codes['plant_sim'], 'process_wall_s': proc_wall,
         'rtf_including_startup': sim / proc_wall, 'exit_codes': codes, 'processes': use,
         'observer': 'state' + (' + setpoint, command (breakdown)' if a.breakdown else '')}
    print_table(['simulated s', 'wall s', 'real-time factor', 'steps/s', 'state msgs',
                 're-sent', 'held steps', 'stalled s', 'RTF w/o stalls', 'plant exit',
                 'wall incl. start-up s'],
                [[sim, wall, r['rtf'], r['steps_per_s'], len(states), resent, held, stalled,
                  r['rtf_without_stalls'], codes['plant_sim'], proc_wall]],
                title=f'Lockstep: {a.sim_duration:g} s at 50 Hz in simulation time, 3 processes'
                      f' (observer: {r["observer"]})')
    print_table(['process', 'CPU % mean', 'RSS MB max'],
                [[k, u['cpu_pct'], u['rss_mb_max']] for k, u in use.items()])
    if stalls_at:
        print(f'stalled on the lockstep timeout after the state of t = '
              f'{", ".join(f"{t:g}" for t in stalls_at)} s (sim time)')
    if a.breakdown:
        r['hops'] = probe.hops()
        print_table(['hop (publish times, DDS source timestamps)', 'median us', 'p90 us',
                     'samples'],
                    [[k, v['median_us'], v['p90_us'], v['samples']]
                     for k, v in r['hops'].items()], title='Where a lockstep step goes')
    met = r['rtf'] >= TARGET_RTF and held == 0 and resent == 0 and codes['plant_sim'] == 0
    print_table(['target', 'measured', 'limit', 'met'],
                [['real-time factor (first to last state)', r['rtf'], TARGET_RTF,
                  'yes' if met else 'NO']], title='Target (issue)')
    return {'facts': facts, 'settings': vars(a), 'lockstep': r, 'logs': tmp,
            'targets': {'rtf': {'measured': r['rtf'], 'limit': TARGET_RTF, 'met': met}}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--mode', choices=('load', 'fast', 'lockstep'), default='load')
    ap.add_argument('--vehicles', type=int, default=10, help='vehicles (mode load)')
    ap.add_argument('--duration', type=float, default=60.0, help='measured window, s')
    ap.add_argument('--layout', choices=('vehicle', 'node'), default='vehicle',
                    help='one process per vehicle, or per node (mode load)')
    ap.add_argument('--rate', type=float, default=100.0, help='control rate, Hz (mode fast)')
    ap.add_argument('--trigger', default='timer',
                    help='depth_controller trigger (mode fast): timer, or event where the '
                    'installed controller has it (a step on each state)')
    ap.add_argument('--sim-duration', type=float, default=120.0,
                    help='simulated s (mode lockstep)')
    ap.add_argument('--probe', nargs='+', default=['state', 'controller_state', 'delta_s_cmd'],
                    choices=('state', 'controller_state', 'delta_s_cmd'),
                    help='topics the probe takes per vehicle (modes load, fast); '
                    '`--probe controller_state` = missed cycles and jitter only, no latency, '
                    "a third of the probe's load")
    ap.add_argument('--breakdown', action='store_true',
                    help='lockstep: also time each hop (adds a reader on four topics)')
    ap.add_argument('--smoke', action='store_true', help='--duration 5 --vehicles 2 '
                    '(lockstep: --sim-duration 10)')
    ap.add_argument('--keep-logs', action='store_true',
                    help="keep the nodes' logs (kept anyway when a run fails)")
    ap.add_argument('--json', metavar='PATH', help="write the results as JSON ('-' = stdout)")
    a = ap.parse_args(argv)
    if a.smoke:
        a.duration, a.vehicles, a.sim_duration = 5.0, 2, 10.0
    if 'ROS_DOMAIN_ID' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(200 + os.getpid() % 30)
    facts = machine_facts()
    facts['ros_domain_id'] = os.environ['ROS_DOMAIN_ID']
    facts['discovery_range'] = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print_facts(facts)
    result = run_lockstep(a, facts) if a.mode == 'lockstep' else run_control(a, facts)
    if not a.keep_logs:      # a failed run raised before this and keeps its logs
        shutil.rmtree(result['logs'], ignore_errors=True)
        result['logs'] = None
    if a.json:
        write_json(a.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""Benchmark: each figure of issues 12 and 20 against its floor, measured side by side in ONE run.

    source scripts/env.sh && python bench/bench_ratios.py [--rounds 3] [--json out.json]
    python bench/bench_ratios.py --quick            # 1 round, shorter loop timing

Lockstep, 120 s of simulation time at 50 Hz (config/autopilot.yaml + config/sim_lockstep.yaml),
the runs alternating round by round (A B C ... A B C ...) so that a change of the machine's load
hits all of them alike:

| run | what | floor (bench/floor_lockstep.py) |
| --- | --- | --- |
| composed | ``compose --nodes plant controller setpoint`` | ``--layout one --setpoint`` |
| + recorder | the same + ``recorder`` (MCAP, sim time) | ``... --recorder`` (raw, takes only) |
| separate | setpoint, depth_controller, plant_sim: 3 processes | ``--layout split --setpoint`` |

plus the two-process floor (plant + controller, ``--layout split``) and the one-process floor
without the setpoint for reference. Wall time: as plant_sim logs it ("120.00 s simulated in X s
wall": from its first state, the start-up handshake included, to the last step); the floors
measure theirs the same way. Real-time factor = 120 / wall; ratio = RTF / RTF of the floor,
per round (the two ran next to each other), median over the rounds. CPU per step: user +
system time of every process of the run (RUSAGE_CHILDREN) / 6001 steps, start-up included;
its ratio is floor / project (1 = as cheap as the floor). Before each run the same run is made
with one step (sim.duration 0.02 s; ``--no-startup`` skips it): its CPU is the run's start-up
(interpreter, imports, parameter files, nodes, discovery, shutdown), and CPU per step without
start-up = (run CPU - start-up CPU) / (6001 - 2) steps, with its own ratio. The recorder's bag is
checked complete (6001 messages on each lockstep topic, from its closing log line).

In process: one closed-loop step (``DepthPlanePlant.measure`` + ``DualLoopController.update``
with pitch rate, depth rate and speed + ``step``) with the vehicle configuration of
config/autopilot.yaml (observer, reference model, speed scheduling on), each step timed alone,
120 s at the controller's 50 Hz, one warm-up round; the paper's fuzzy controller single call
(200 inputs, bench_fuzzy.py's method and inputs). The load average is recorded with each figure.
"""

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from _common import machine_facts, NoGC, print_facts, summarize_ns
from ament_index_python.packages import get_package_prefix
from bench_fuzzy import make_inputs, time_single

from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.fuzzy import paper_controller
from auv_depth_control.parameters.controller import controller_from_params, CONTROLLER_PARAMS
from auv_depth_control.parameters.schema import load_yaml_params
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.remus import plant_for

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
AUTOPILOT_YAML = os.path.join(REPO, 'config', 'autopilot.yaml')
LOCKSTEP_YAML = os.path.join(REPO, 'config', 'sim_lockstep.yaml')
FLOOR = os.path.join(HERE, 'floor_lockstep.py')
DURATION = 120.0
STEPS = int(DURATION * 50) + 1
TARGETS = {'composed_recorder_rtf': 100.0, 'composed_vs_floor': 0.8, 'separate_vs_floor': 0.9,
           'loop_step_us': 30.0, 'fuzzy_call_us': 5.0}
_WALL = re.compile(r'simulated in ([0-9.]+) s wall')
_BAG = re.compile(r'bag closed: (\d+) messages (.*)')


def exe(pkg, name):
    return os.path.join(get_package_prefix(pkg), 'lib', pkg, name)


def ros_args(subscribers, duration=DURATION):
    return ['--ros-args', '--params-file', AUTOPILOT_YAML, '--params-file', LOCKSTEP_YAML,
            '-p', f'plant_sim:sim.duration:={duration}',
            '-p', f'plant_sim:sim.wait_for_subscribers:={subscribers}']


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _cpu_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_composed(domain, tmp, recorder, duration=DURATION):
    cmd = [exe('auv_plant_sim', 'compose'), '--nodes', 'plant', 'controller', 'setpoint']
    subs = 1
    if recorder:
        bag = os.path.join(tmp, f'bag_{time.monotonic_ns()}')
        cmd += ['recorder', '--record-args', '-o', bag, '-s', 'mcap', '--use-sim-time']
        subs = 2
    cmd += ros_args(subs, duration)
    t0 = time.monotonic()
    out = subprocess.run(cmd, env=_env(domain), capture_output=True, text=True, timeout=300)
    proc_wall = time.monotonic() - t0
    log = out.stdout + out.stderr
    m = _WALL.search(log)
    if out.returncode != 0 or not m:
        raise RuntimeError(f'compose failed ({out.returncode}):\n{log[-3000:]}')
    res = {'wall_s': float(m.group(1)), 'process_wall_s': proc_wall,
           'held_steps': log.count('stepping with'), 'failsafes': log.count('failsafe:')}
    if recorder and duration == DURATION:
        b = _BAG.search(log)
        counts = dict(re.findall(r'(/[\w/]+): (\d+)', b.group(2))) if b else {}
        res['bag_counts'] = {k: int(v) for k, v in counts.items()}
        res['bag_complete'] = all(int(counts.get(t, 0)) >= STEPS for t in (
            '/state', '/delta_s_cmd', '/depth_setpoint', '/controller_state', '/clock'))
    return res


def run_separate(domain, tmp, duration=DURATION):
    env = _env(domain)
    args = ros_args(1, duration)
    logs = {n: open(os.path.join(tmp, f'{n}.log'), 'w+') for n in
            ('setpoint', 'depth_controller', 'plant_sim')}
    procs = [subprocess.Popen([exe('auv_depth_control', n)] + args, env=env, stdout=logs[n],
                              stderr=subprocess.STDOUT) for n in ('setpoint', 'depth_controller')]
    t0 = time.monotonic()
    plant = subprocess.Popen([exe('auv_plant_sim', 'plant_sim')] + args, env=env,
                             stdout=logs['plant_sim'], stderr=subprocess.STDOUT)
    try:
        plant.wait(timeout=300)
    finally:
        _stop(procs + [plant])
    proc_wall = time.monotonic() - t0
    text = {}
    for n, f in logs.items():
        f.seek(0)
        text[n] = f.read()
        f.close()
    m = _WALL.search(text['plant_sim'])
    if plant.returncode != 0 or not m:
        raise RuntimeError(f'plant_sim failed ({plant.returncode}):\n{text["plant_sim"][-3000:]}')
    return {'wall_s': float(m.group(1)), 'process_wall_s': proc_wall,
            'held_steps': text['plant_sim'].count('stepping with'),
            'failsafes': text['depth_controller'].count('failsafe:')}


def run_floor(domain, *args, duration=DURATION):
    out = subprocess.run([sys.executable, FLOOR, *args, '--duration', str(duration)],
                         env=_env(domain), capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        raise RuntimeError(f'floor {args} failed:\n{out.stderr[-3000:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


RUNS = {   # name: fn(domain, tmp, duration)
    'composed': lambda d, tmp, s: run_composed(d, tmp, False, s),
    'floor_one_setpoint': lambda d, tmp, s: run_floor(d, '--layout', 'one', '--setpoint',
                                                      duration=s),
    'composed_recorder': lambda d, tmp, s: run_composed(d, tmp, True, s),
    'floor_one_recorder': lambda d, tmp, s: run_floor(d, '--layout', 'one', '--setpoint',
                                                      '--recorder', duration=s),
    'separate': run_separate,
    'floor_split_setpoint': lambda d, tmp, s: run_floor(d, '--layout', 'split', '--setpoint',
                                                        duration=s),
    'floor_split': lambda d, tmp, s: run_floor(d, '--layout', 'split', duration=s),
    'floor_one': lambda d, tmp, s: run_floor(d, '--layout', 'one', duration=s),
}
# The start-up run: one lockstep step after t_0 (everything a run does before and after its
# steps: interpreter, imports, parameter files, nodes, discovery, the handshake, shutdown).
STARTUP_DURATION = 0.02
STARTUP_STEPS = 2
RATIOS = {   # name: (numerator run, denominator run): issue 20's table first
    'composed_vs_floor': ('composed', 'floor_one_setpoint'),
    'composed_recorder_vs_floor_recorder': ('composed_recorder', 'floor_one_recorder'),
    'separate_vs_floor': ('separate', 'floor_split_setpoint'),
    'composed_vs_floor_no_setpoint': ('composed', 'floor_one'),
    'composed_recorder_vs_composed': ('composed_recorder', 'composed'),
    'composed_vs_separate': ('composed', 'separate'),
}


def lockstep(rounds, domain, only=None, startup=True):
    tmp = tempfile.mkdtemp(prefix='bench_ratios_')
    runs = {k: v for k, v in RUNS.items() if not only or k in only}
    per = {k: [] for k in runs}
    for r in range(rounds):
        for name, fn in runs.items():
            cpu0 = None
            if startup:   # the same run with one step: its start-up and shutdown CPU
                cpu = _cpu_children()
                fn(domain, tmp, STARTUP_DURATION)
                cpu0 = _cpu_children() - cpu
            load = os.getloadavg()[0]
            cpu = _cpu_children()
            res = fn(domain, tmp, DURATION)
            total = _cpu_children() - cpu
            res['cpu_per_step_us'] = total / STEPS * 1e6   # all processes, start-up included
            res['rtf'] = DURATION / res['wall_s']
            res['load_before'] = load
            extra = ''
            if cpu0 is not None:
                res['startup_cpu_s'] = cpu0
                res['cpu_per_step_no_startup_us'] = (total - cpu0) / (STEPS - STARTUP_STEPS) * 1e6
                extra = (f'  without start-up {res["cpu_per_step_no_startup_us"]:6.0f} us '
                         f'(start-up {cpu0:.2f} s CPU)')
            per[name].append(res)
            print(f'  round {r + 1} {name:22s} wall {res["wall_s"]:6.2f} s  RTF '
                  f'{res["rtf"]:6.1f}x  CPU/step {res["cpu_per_step_us"]:6.0f} us{extra}  '
                  f'(load {load:.2f})', flush=True)
    summary = {k: {'rtf_median': statistics.median(x['rtf'] for x in v),
                   'cpu_per_step_us_median': statistics.median(x['cpu_per_step_us'] for x in v),
                   'wall_median_s': statistics.median(x['wall_s'] for x in v),
                   'cpu_per_step_no_startup_us_median': _median(
                       v, 'cpu_per_step_no_startup_us'),
                   'startup_cpu_s_median': _median(v, 'startup_cpu_s'),
                   'rtf_min': min(x['rtf'] for x in v), 'rtf_max': max(x['rtf'] for x in v),
                   'load_median': statistics.median(x['load_before'] for x in v)}
               for k, v in per.items()}
    ratios = {}
    for name, (a, b) in RATIOS.items():
        if a not in per or b not in per:
            continue
        rs = [x['rtf'] / y['rtf'] for x, y in zip(per[a], per[b])]
        cs = [y['cpu_per_step_us'] / x['cpu_per_step_us'] for x, y in zip(per[a], per[b])]
        ratios[name] = {'median': statistics.median(rs), 'min': min(rs), 'max': max(rs),
                        'cpu_median': statistics.median(cs)}
        if all('cpu_per_step_no_startup_us' in x for x in per[a] + per[b]):
            ratios[name]['cpu_no_startup_median'] = statistics.median(
                y['cpu_per_step_no_startup_us'] / x['cpu_per_step_no_startup_us']
                for x, y in zip(per[a], per[b]))
    return {'runs': per, 'summary': summary, 'ratios': ratios}


def _median(runs, key):
    vals = [x[key] for x in runs if key in x]
    return statistics.median(vals) if vals else None


def loop_step(rounds):
    """Per-step samples of the closed loop with the vehicle configuration."""
    cp = load_yaml_params([AUTOPILOT_YAML], 'depth_controller', CONTROLLER_PARAMS)
    cfg, _ = controller_from_params(cp)
    model, actuator, disturbance, noise, x0 = plant_from_params(
        load_yaml_params([AUTOPILOT_YAML], 'plant_sim', PLANT_PARAMS))
    dt = 1.0 / cp['rate_hz']
    n = int(round(DURATION / dt)) + 1
    pc = time.perf_counter_ns
    samples, medians = [], []
    for r in range(rounds + 1):
        plant = plant_for(model, dt, actuator, disturbance, noise, x0)
        ctrl = DualLoopController(cfg, dt)
        measure, update, step = plant.measure, ctrl.update, plant.step
        rs = [0] * n
        with NoGC():
            for k in range(n):
                t0 = pc()
                m = measure()
                step(update(10.0, m.depth, m.pitch, 0.0, pitch_rate=m.pitch_rate,
                            depth_rate=m.depth_rate, speed=m.speed))
                rs[k] = pc() - t0
        if r:
            samples += rs
            medians.append(statistics.median(rs) / 1e3)
    st = summarize_ns(samples)
    st.update(round_medians_us=medians, mode=cfg.mode, observer=cfg.observer.enabled,
              reference=cfg.reference.enabled, speed_scheduling=cfg.speed_scheduling,
              final_depth=plant.state[1], load=os.getloadavg()[0])
    return st


def fuzzy_call(rounds, budget):
    xs, ys = make_inputs(200, 20240601)
    st = time_single(paper_controller(), xs, ys, rounds, budget)
    st['load'] = os.getloadavg()[0]
    return st


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--skip-lockstep', action='store_true')
    ap.add_argument('--only', nargs='+', choices=list(RUNS),
                    help='these lockstep runs only (ratios of the pairs among them)')
    ap.add_argument('--no-startup', action='store_true',
                    help="skip the one-step runs that measure each run's start-up CPU")
    ap.add_argument('--domain', type=int, default=190 + os.getpid() % 10)
    ap.add_argument('--json')
    a = ap.parse_args(argv)
    facts = machine_facts()
    print_facts(facts)
    out = {'facts': facts, 'targets': TARGETS}
    rounds = 1 if a.quick else a.rounds
    if not a.skip_lockstep:
        print(f'lockstep, {DURATION:g} s at 50 Hz, {rounds} rounds:')
        out['lockstep'] = lockstep(rounds, a.domain, a.only, not a.no_startup)
    out['loop_step'] = loop_step(1 if a.quick else 5)
    out['fuzzy_call'] = fuzzy_call(2 if a.quick else 5, 0.3 if a.quick else 1.0)
    facts['loadavg_1min_after'] = os.getloadavg()[0]
    if 'lockstep' in out:
        def num(v, fmt):
            return '-' if v is None else format(v, fmt)
        print('\n| run | RTF median | min | max | CPU/step us (with start-up) | CPU/step us '
              '(without) | start-up CPU s | wall median s | load |')
        print('| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |')
        for k, s in out['lockstep']['summary'].items():
            print(f'| {k} | {s["rtf_median"]:.1f} | {s["rtf_min"]:.1f} | {s["rtf_max"]:.1f} | '
                  f'{s["cpu_per_step_us_median"]:.0f} | '
                  f'{num(s["cpu_per_step_no_startup_us_median"], ".0f")} | '
                  f'{num(s["startup_cpu_s_median"], ".2f")} | {s["wall_median_s"]:.2f} | '
                  f'{s["load_median"]:.2f} |')
        print('\n| ratio (project / floor) | RTF median | min | max | CPU per step median '
              '(with start-up) | CPU per step median (without) |')
        print('| --- | ---: | ---: | ---: | ---: | ---: |')
        for k, s in out['lockstep']['ratios'].items():
            print(f'| {k} | {s["median"]:.3f} | {s["min"]:.3f} | {s["max"]:.3f} | '
                  f'{s["cpu_median"]:.3f} | {num(s.get("cpu_no_startup_median"), ".3f")} |')
        bags = [r.get('bag_complete') for r in out['lockstep']['runs'].get(
            'composed_recorder', [])]
        print(f'\nrecorder bags complete: {bags}')
    ls, fz = out['loop_step'], out['fuzzy_call']
    print(f'\nloop step (vehicle config, mode {ls["mode"]}): median {ls["median_us"]:.2f} us, '
          f'p90 {ls["p90_us"]:.2f} us, rounds {["%.2f" % v for v in ls["round_medians_us"]]} '
          f'(load {ls["load"]:.2f})')
    print(f'fuzzy single call: median {fz["median_us"]:.2f} us, p90 {fz["p90_us"]:.2f} us, '
          f'rounds {["%.2f" % v for v in fz["round_medians_us"]]} (load {fz["load"]:.2f})')
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(out, f, indent=1, default=str)
    return 0


if __name__ == '__main__':
    sys.exit(main())

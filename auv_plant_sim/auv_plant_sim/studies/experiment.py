"""paper_experiment: the paper's experiment through the real nodes, then the report.

For each controller mode and scenario it starts plant_sim, depth_controller, setpoint and the
recorder as separate processes (the executables `ros2 run` would start) on a ROS domain of the
run's own, in simulation-time lockstep; waits for the plant to finish the scenario, stops the
others (SIGINT, so the recorder closes its bag), keeps the bag, and finally writes the report
(markdown, CSV, JSON, PNG) into one folder.

    paper_experiment [--out out/paper] [--preset table1] [--modes ...] [--scenarios ...]
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
import os
import signal
import subprocess
import sys
import time

import yaml

from auv_depth_control.dual_loop import MODES
from auv_depth_control.model import PRESETS
from auv_depth_control.parameters.files import find_config
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, scenario_parameters

__all__ = ['run_one', 'main']


def executable(package, name):
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def _stop(proc, sig, timeout):
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _wait_recorder_ready(log, proc, timeout=30.0):
    """Wait until the recorder has subscribed to the topics that exist before the plant
    starts (it logs each subscription), so that it records the run from its first step."""
    need = ('/state ', '/depth_setpoint ', '/delta_s_cmd ', '/controller_state ')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f'the recorder exited with {proc.returncode}, see {log}')
        with open(log) as f:
            text = f.read()
        if all(f'subscribed {t}' in text for t in need):
            return
        time.sleep(0.05)   # polling another process's log: nothing to spin
    raise RuntimeError(f'the recorder did not subscribe within {timeout} s, see {log}')


def run_one(preset, mode, scenario, out, domain_id, storage='mcap', timeout=300.0):
    """Run one scenario; returns (bag path, wall seconds)."""
    name = f'{preset}__{mode}__{scenario}'
    bag = os.path.join(out, 'bags', name)
    logs = os.path.join(out, 'logs')
    os.makedirs(logs, exist_ok=True)
    os.makedirs(os.path.dirname(bag), exist_ok=True)
    params = scenario_parameters(PAPER_SCENARIOS[scenario])
    params['plant_sim']['model.preset'] = preset
    params['plant_sim']['sim.wait_for_subscribers'] = 2   # controller and recorder
    params['depth_controller'] = {'mode': mode}
    run_yaml = os.path.join(out, 'params', f'{name}.yaml')
    os.makedirs(os.path.dirname(run_yaml), exist_ok=True)
    with open(run_yaml, 'w') as f:
        yaml.safe_dump({n: {'ros__parameters': p} for n, p in params.items()}, f)
    args = ['--ros-args', '--params-file', find_config('paper.yaml'),
            '--params-file', find_config('sim_lockstep.yaml'), '--params-file', run_yaml]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = {}
    t0 = time.monotonic()
    try:
        def start(key, cmd):
            log = open(os.path.join(logs, f'{name}.{key}.log'), 'w')
            procs[key] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

        start('recorder', [executable('auv_depth_control', 'recorder'), '--output', bag,
                           '--storage', storage, '--use-sim-time'])
        start('setpoint', [executable('auv_depth_control', 'setpoint')] + args)
        start('controller', [executable('auv_depth_control', 'depth_controller')] + args)
        _wait_recorder_ready(os.path.join(logs, f'{name}.recorder.log'), procs['recorder'])
        start('plant', [executable('auv_plant_sim', 'plant_sim')] + args)
        plant = procs['plant']
        try:
            plant.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f'{name}: the plant did not finish within {timeout} s') from None
        if plant.returncode != 0:
            raise RuntimeError(f'{name}: plant_sim exited with {plant.returncode}, see {logs}')
    finally:
        # Let the recorder take the last messages, then stop everyone cleanly.
        time.sleep(0.3)
        for key in ('setpoint', 'controller', 'recorder'):
            if key in procs:
                _stop(procs[key], signal.SIGINT, 10.0)
        for p in procs.values():
            _stop(p, signal.SIGTERM, 5.0)
    return bag, time.monotonic() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description="Run the paper's experiment through the nodes.")
    p.add_argument('--out', default=os.path.join('out', 'paper'))
    p.add_argument('--preset', default='table1', choices=sorted(PRESETS))
    p.add_argument('--modes', nargs='+', default=list(MODES), choices=MODES)
    p.add_argument('--scenarios', nargs='+', default=list(PAPER_SCENARIOS),
                   choices=list(PAPER_SCENARIOS))
    p.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    p.add_argument('--domain-base', type=int, default=60)
    p.add_argument('--no-robustness', action='store_true')
    p.add_argument('--jobs', type=int, default=2, help='runs at a time (default 2)')
    args = p.parse_args(argv)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    runs = [(m, s) for m in args.modes for s in args.scenarios]
    t_all = time.monotonic()
    print(f'{len(runs)} runs, {args.jobs} at a time, bags in {os.path.join(out, "bags")}',
          flush=True)

    def one(i):
        mode, sc = runs[i]
        bag, wall = run_one(args.preset, mode, sc, out, args.domain_base + i % 40,
                            args.storage)
        dur = PAPER_SCENARIOS[sc].duration
        print(f'[{i + 1:2d}/{len(runs)}] {args.preset} {mode:10s} {sc:12s} {dur:4.0f} s sim in '
              f'{wall:5.1f} s wall', flush=True)
        return bag

    # Runs are independent (a ROS domain each); a run keeps about one core busy.
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        bags = list(pool.map(one, range(len(runs))))
    print('writing the report ...', flush=True)
    from auv_plant_sim.studies.report import write_report
    elapsed = time.monotonic() - t_all
    write_report(bags, out, robustness=not args.no_robustness,
                 extra=f'Experiment wall time: {elapsed:.0f} s for {len(runs)} runs.')
    print(f'done in {time.monotonic() - t_all:.0f} s; report: {os.path.join(out, "report.md")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

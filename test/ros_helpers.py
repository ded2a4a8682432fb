"""Helpers of the launch-free integration tests (importable: setup.cfg puts test/ on the path)."""

import os
import subprocess
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# A checkout's config/ links to the packages' files (auv_depth_control/config: the controller
# side, autopilot.yaml; auv_plant_sim/config: the simulator side, plant_sim.yaml,
# sim_lockstep.yaml, the paper's and the studies' configurations).
CONFIG = os.path.join(REPO, 'config')
AUTOPILOT_YAML = os.path.join(CONFIG, 'autopilot.yaml')
PLANT_YAML = os.path.join(CONFIG, 'plant_sim.yaml')
LOCKSTEP_YAML = os.path.join(CONFIG, 'sim_lockstep.yaml')


def wait_for(condition, timeout, executor=None, step=0.05):
    """Spin ``executor`` (or poll, for an external process) until ``condition()`` or
    ``timeout`` s on the steady clock; returns whether the condition came true."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        if executor is not None:
            executor.spin_once(timeout_sec=step)
        else:
            time.sleep(step)  # nothing to spin: the condition is another process's
    return True


def params_args(*files, overrides=()):
    args = ['--ros-args']
    for f in files:
        args += ['--params-file', f]
    for o in overrides:
        args += ['-p', o]
    return args


def stop_processes(procs, timeout=10.0):
    """SIGTERM every process still running, then wait for each (SIGKILL after ``timeout`` s)."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()

"""Helpers of the launch-free integration tests (importable: setup.cfg puts test/ on the path)."""

import hashlib
import itertools
import os
import signal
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

# ---- ROS domains of the tests ------------------------------------------------------------------
# Every test process takes a block of 10 domains (its tests use them in turn, so a test's domain
# is not the one its predecessor's late processes may still be on).
# - AUV_TEST_DOMAINS=A,B,C: explicit block starts; a serial run takes A, pytest-xdist worker k
#   (gw<k>) the k-th (it must be given: too few is an error).
# - ROS_DOMAIN_ID=D: a serial run takes D..D+9, worker k D+10k..D+10k+9 (so -n 2 with D=150
#   uses 150..169).
# - neither: domains 100..199, the run's blocks offset by the pid (serial) or the xdist run id
#   (workers), for runs side by side.
# Under xdist the worker's ROS_DOMAIN_ID is set to its block's first domain (root conftest), so
# a process or a context started without an explicit domain stays inside the block too.
DOMAINS_PER_BLOCK = 10


def xdist_worker():
    """This process's pytest-xdist worker number (gw<k>), or None outside xdist."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    return int(worker[2:]) if worker.startswith('gw') and worker[2:].isdigit() else None


def _domain_block():
    """(base, first, span, modulo) of this test process's domains: the n-th is
    base + (first + n % span) % modulo."""
    worker = xdist_worker()
    explicit = os.environ.get('AUV_TEST_DOMAINS', '').strip()
    env = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if explicit:
        starts = [int(s) for s in explicit.split(',') if s.strip()]
        k = worker or 0
        if k >= len(starts):
            raise RuntimeError(f'AUV_TEST_DOMAINS={explicit}: no block for xdist worker gw{k}')
        return 0, starts[k], DOMAINS_PER_BLOCK, 233
    if env:
        return 0, int(env) + DOMAINS_PER_BLOCK * (worker or 0), DOMAINS_PER_BLOCK, 233
    if worker is None:
        return 100, (os.getpid() % 50) * 2, 100, 100
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID', '')
    offset = int(hashlib.sha1(run.encode()).hexdigest(), 16) % 10
    return 100, ((offset + worker) % 10) * DOMAINS_PER_BLOCK, DOMAINS_PER_BLOCK, 100


_BLOCK = _domain_block()   # once: the root conftest then sets a worker's ROS_DOMAIN_ID from it
_domains = itertools.count(0)


def domain_block_start():
    """The first ROS domain of this test process (see above)."""
    base, first, _, modulo = _BLOCK
    return base + first % modulo


def next_domain_id():
    """The next domain of this test process's block, in turn."""
    base, first, span, modulo = _BLOCK
    return base + (first + next(_domains) % span) % modulo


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


def wait_while_progressing(condition, progress, stall, executor=None, step=0.05):
    """``wait_for`` without a wall-clock bound on the whole: spin (or poll) until
    ``condition()``, failing only when ``progress()`` (e.g. the plant's simulated time, the
    probe's sample count) has not changed for ``stall`` s on the steady clock. A loaded
    machine makes a run slow, not wrong; a stuck run still fails. Returns whether the
    condition came true."""
    last, since = progress(), time.monotonic()
    while not condition():
        now = progress()
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since > stall:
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
    """SIGTERM every process still running, then wait for each (SIGKILL after ``timeout`` s).
    A process started with ``start_new_session=True`` (e.g. ``ros2 launch``) is a group
    leader: its whole group is killed at the end, so no child it started outlives the test
    (a launch killed on the timeout leaves its nodes running otherwise)."""
    leaders = set()
    for p in procs:
        try:
            if os.getpgid(p.pid) == p.pid:
                leaders.add(p.pid)
        except ProcessLookupError:
            pass
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    for pgid in leaders:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

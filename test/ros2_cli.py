"""The real ``ros2`` command line (ros2cli, ros2lifecycle, ros2launch) for the tests that use
it: on a machine with ROS 2 Jazzy from apt it comes with the distribution; here
``scripts/setup.sh`` installs it from ``../shared/vendor`` (upstream sources). Where it is
absent, those tests skip with the reason; they never fail for it."""

import os
import shutil
import subprocess
import time

import pytest

__all__ = ['executable', 'require_ros2', 'ros2', 'ros2_until', 'ros_env']


def require_ros2(*verbs):
    """The path of ``ros2`` after checking it offers ``verbs`` (e.g. 'lifecycle', 'launch');
    skips the test with the reason otherwise."""
    exe = shutil.which('ros2')
    if exe is None:
        pytest.skip('no `ros2` command (ros2cli): install ROS 2 Jazzy, or run scripts/setup.sh '
                    'with ../shared/vendor present (see docs/development.md)')
    for verb in verbs:
        module = {'lifecycle': 'ros2lifecycle', 'launch': 'ros2launch'}.get(verb)
        if module is not None:
            try:
                __import__(module)
            except ImportError as e:
                pytest.skip(f'`ros2 {verb}` unavailable ({module}: {e})')
    if 'launch' in verbs:
        try:
            import composition_interfaces  # noqa: F401 - launch_ros imports it
        except ImportError:
            pytest.skip('`ros2 launch` needs composition_interfaces (source '
                        '.ros2-tools/install/local_setup.bash, done by scripts/env.sh)')
    return exe


def ros_env(domain_id):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')


# The ros2cli commands whose verbs take ``--no-daemon`` (ros2cli.node.strategy). Without it the
# first call in a domain spawns a ``ros2 daemon`` that outlives the suite by up to 2 hours, one
# per test domain; with it each call discovers the graph itself (0.5 s of spinning).
DAEMONLESS = ('lifecycle', 'node', 'topic', 'service', 'param', 'action')
NOT_FOUND = 'Node not found'


def ros2(args, env, timeout=60.0):
    """Run ``ros2 ARGS``: (exit status, stdout + stderr). The commands of ``DAEMONLESS`` run
    with ``--no-daemon``; while one answers only 'Node not found' (its own discovery has not
    seen the node yet, and it did nothing) it is run again, until ``timeout`` s."""
    args = list(args)
    if args and args[0] in DAEMONLESS and '--no-daemon' not in args:
        args.append('--no-daemon')
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            r = subprocess.run(['ros2', *args], env=env, capture_output=True, text=True,
                               timeout=max(1.0, left))
        except subprocess.TimeoutExpired as e:
            return None, f'timed out after {timeout} s: {e.stdout or ""}{e.stderr or ""}'
        out = r.stdout + r.stderr
        if out.strip() != NOT_FOUND or deadline - time.monotonic() < 1.0:
            return r.returncode, out


def ros2_until(args, env, accept, timeout=90.0):
    """Repeat ``ros2 ARGS`` until ``accept(output)`` (discovery of a new node takes a few
    seconds, during which ros2cli says 'Node not found') or ``timeout`` s; returns the last
    output, for the assertion."""
    deadline = time.monotonic() + timeout
    out = ''
    while time.monotonic() < deadline:
        rc, out = ros2(args, env, timeout=max(5.0, deadline - time.monotonic()))
        if rc == 0 and accept(out):
            return out
    return out


def executable(package, name):
    """The installed console script, where ``ros2 run`` finds it."""
    from ament_index_python.packages import get_package_prefix
    path = os.path.join(get_package_prefix(package), 'lib', package, name)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(path)
    return path

"""A SIGINT while an executable is still importing gives no traceback (issue 18): each node's
executable is interrupted right after a first module of the package has been imported (seen
in ``-X importtime`` output, before the node module's own line: it is still loading) and at a
later moment of its start-up; it ends without a Python traceback, killed by the SIGINT (as
Python ends on an uncaught one) or cleanly (exit 0) once rclpy handles it.

The first ~0.1-0.4 s, while the setuptools entry script itself imports
``importlib.metadata`` before any of our code runs: test_sigint_entry_scripts.py."""

import os
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix
import pytest

EXES = [('auv_depth_control', 'depth_controller'), ('auv_plant_sim', 'plant_sim'),
        ('auv_depth_control', 'setpoint'), ('auv_depth_control', 'nav_adapter')]


@pytest.mark.parametrize('pkg,exe', EXES)
def test_sigint_during_start_up_gives_no_traceback(tmp_path, domain_id, pkg, exe):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp_path / 'log'))
    path = os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)
    outcomes = []
    for delay in (None, 1.5):     # None: as soon as the package is imported
        p = subprocess.Popen([path], env=dict(env, PYTHONPROFILEIMPORTTIME='1'),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        err_lines = []
        if delay is None:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60:
                line = p.stderr.readline()
                if not line:
                    break
                err_lines.append(line)
                if 'import time:' in line and '| ' in line and \
                        line.split('|')[-1].strip().startswith('auv_depth_control.'):
                    break      # our package is imported; the node module is still loading
            else:
                pytest.fail(f'{exe}: package import never seen')
        else:
            try:
                p.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                pass
        p.send_signal(signal.SIGINT)
        try:
            out, err = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
            pytest.fail(f'{exe} did not end on SIGINT ({delay})')
        err = ''.join(err_lines) + err
        # the node module's own import line had not come yet: it was still importing
        node_mod = f'{pkg}.{exe}_node' if exe != 'depth_controller' else f'{pkg}.controller_node'
        still_importing = delay is None and not any(
            ln.split('|')[-1].strip() == node_mod for ln in err_lines)
        if delay is None:
            assert still_importing, f'{exe}: interrupted too late'
        assert 'Traceback' not in err + out, f'{exe} ({delay}):\n{err[-3000:]}'
        assert p.returncode in (0, -signal.SIGINT), (delay, p.returncode, err[-2000:])
        outcomes.append((delay, p.returncode, still_importing))
    print(f'{exe}: (delay s, exit status, node module still importing) {outcomes}')

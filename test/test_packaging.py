"""Packaging as colcon and ament see it: `colcon test` runs each Python package's own tests
and `colcon test-result` counts them; each package installs its launch files in its share/."""

import os
import re
import subprocess
import sys

from ament_index_python.packages import get_package_share_directory
import pytest
from ros_helpers import REPO

PACKAGES = ('auv_depth_control', 'auv_plant_sim')
# The subset colcon runs of each package (-k): one small file of its own tests (it was
# 'pid or remus', some hundred tests; what is tested is that they run and are counted).
SUBSET = {'auv_depth_control': 'test_pid_textbook', 'auv_plant_sim': 'test_metrics'}


@pytest.mark.parametrize('package', PACKAGES)
def test_colcon_test_runs_and_counts_the_package_tests(package, tmp_path, domain_id):
    """colcon-core picks pytest only when setup.py declares it (extras_require['test']):
    without it `colcon test` prints "Ran 0 tests ... OK". A subset (-k) keeps this quick."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    colcon = [sys.executable, '-c', 'import sys, colcon_core.command as c; sys.exit(c.main())']
    results = tmp_path / 'results'
    r = subprocess.run(colcon + [
        'test', '--packages-select', package,
        '--base-paths', 'auv_interfaces', 'auv_plant_sim', 'auv_depth_control',
        '--build-base', str(tmp_path / 'build'), '--install-base', os.path.join(REPO, 'install'),
        '--test-result-base', str(results), '--pytest-args', '-k', SUBSET[package]],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run(colcon + ['test-result', '--test-result-base', str(results)],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    m = re.search(r'Summary: (\d+) tests, (\d+) errors, (\d+) failures', r.stdout)
    assert m, r.stdout + r.stderr
    tests, errors, failures = map(int, m.groups())
    assert tests > 0 and errors == 0 and failures == 0, r.stdout


def test_launch_files_are_installed():
    for package, name in (('auv_plant_sim', 'simulation.launch.py'),
                          ('auv_depth_control', 'autopilot.launch.py')):
        path = os.path.join(get_package_share_directory(package), 'launch', name)
        assert os.path.isfile(path), path

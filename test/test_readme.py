"""The README's commands, run as written: every ```bash block, in order, from the repository
root in a fresh bash (each block must work on its own, as a newcomer pastes it).

One adaptation, said here: the quick start's test command (`bash scripts/test.sh`, what CI
runs through .ci/run) gets `-m 'not timing' --collect-only -q` added, so that it sets up, lints,
type-checks and collects the tests but does not run the suite from inside the suite.
Blocks that use `ros2` skip, with the reason, where the ros2 command line is absent.

The table of executables: each one runs by its bare name after `source scripts/env.sh`, and
`EXE --help` prints its usage and exits 0 at once, without starting a node or a run (no log
line of a node, no process left waiting on DDS).
"""

import os
import re
import shutil
import subprocess

import pytest
from ros2_cli import require_ros2, ros_env
from ros_helpers import REPO

README = os.path.join(REPO, 'README.md')


def executables():
    """The executables of the README's table (its second column)."""
    text = open(README).read()
    return re.findall(r'^\| auv_\w+ \| `(\w+)` \|', text, flags=re.M)


def blocks():
    text = open(README).read()
    return re.findall(r'^```bash\n(.*?)^```', text, flags=re.S | re.M)


def test_readme_has_a_quick_start_in_its_first_screen():
    lines = open(README).read().split('\n')
    first = '\n'.join(lines[:60])
    assert 'bash scripts/setup.sh' in first and 'bash scripts/test.sh' in first
    assert len(blocks()) >= 4


@pytest.mark.parametrize('index', range(len(blocks())))
def test_readme_block_runs(index, domain_id):
    code = blocks()[index]
    if 'ros2 ' in code:
        require_ros2('launch', 'lifecycle')
    code = re.sub(r'^bash scripts/test\.sh\b(.*)$',
                  r"bash scripts/test.sh\1 -m 'not timing' --collect-only -q", code,
                  flags=re.MULTILINE)
    if 'out/quickstart' in code:
        shutil.rmtree(os.path.join(REPO, 'out', 'quickstart'), ignore_errors=True)
    r = subprocess.run(['bash', '-e', '-o', 'pipefail', '-c', code], cwd=REPO,
                       env=ros_env(domain_id), capture_output=True, text=True, timeout=900)
    out = r.stdout + r.stderr
    assert r.returncode == 0, f'README block {index}:\n{code}\n---\n{out[-4000:]}'
    if 'replay_check' in code:
        assert 'PASS' in out and 'stored with the bag' in out, out[-3000:]
    if 'plant_sim --ros-args' in code:
        assert '20.00 s simulated' in out, out[-3000:]


def test_readme_lists_every_console_script():
    """The table has every console script of both packages' setup.py, and nothing else."""
    declared = set()
    for pkg in ('auv_depth_control', 'auv_plant_sim'):
        with open(os.path.join(REPO, pkg, 'setup.py')) as f:
            declared |= set(re.findall(r"^\s+'(\w+) = [\w.]+:\w+',$", f.read(), flags=re.M))
    assert declared and sorted(executables()) == sorted(declared)


@pytest.mark.parametrize('exe', executables())
def test_readme_executable_help_starts_nothing(exe, domain_id):
    path = shutil.which(exe)
    assert path, f'{exe}: not on PATH after source scripts/env.sh'
    r = subprocess.run([path, '--help'], env=ros_env(domain_id), capture_output=True,
                       text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 0 and r.stdout.startswith('usage:'), out[-2000:]
    assert '[INFO]' not in out and '[WARN]' not in out and '[ERROR]' not in out, out[-2000:]

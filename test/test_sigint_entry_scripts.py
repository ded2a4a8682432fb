"""A SIGINT in the first moments of any executable, while setuptools' entry script is still
importing ``importlib.metadata`` (before any of the packages' code), ends it quietly: killed
by the SIGINT as Python ends on an uncaught one, no traceback (issue 18; before the fix a
KeyboardInterrupt traceback from importlib, ``re`` or the package's first import).

Every console script of both packages is started with ``-X importtime`` output and
interrupted as soon as the interpreter reports importing ``importlib.metadata`` (the entry
script's own first work); and the installed scripts are checked to carry the guard
(entry_scripts.py, installed by setup.py's cmdclass). What is left: a SIGINT before the
interpreter runs the script's first line (its own start-up, a few tens of ms) is Python's.
"""

import os
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix
import pytest

PACKAGES = ('auv_depth_control', 'auv_plant_sim')


def _scripts():
    out = []
    for pkg in PACKAGES:
        d = os.path.join(get_package_prefix(pkg), 'lib', pkg)
        out += [(pkg, name) for name in sorted(os.listdir(d))
                if os.access(os.path.join(d, name), os.X_OK)]
    return out


SCRIPTS = _scripts()


def test_every_installed_script_carries_the_guard():
    assert len(SCRIPTS) >= 15
    for pkg, name in SCRIPTS:
        text = open(os.path.join(get_package_prefix(pkg), 'lib', pkg, name)).read()
        guard, load = text.find('_signal.signal(_signal.SIGINT, _interrupted)'), \
            text.find('load_entry_point(')
        assert 0 < guard < text.find('\nimport re') and guard < load, name
        assert '_signal.signal(_signal.SIGINT, _signal.default_int_handler)' in text, name


@pytest.mark.parametrize('pkg,name', SCRIPTS)
def test_sigint_while_the_entry_script_imports_gives_no_traceback(tmp_path, domain_id, pkg,
                                                                   name):
    path = os.path.join(get_package_prefix(pkg), 'lib', pkg, name)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str(tmp_path / 'log'),
               PYTHONPROFILEIMPORTTIME='1')
    p = subprocess.Popen([path], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    seen, t0 = [], time.monotonic()
    while time.monotonic() - t0 < 60:
        line = p.stderr.readline()
        if not line:
            break
        seen.append(line)
        if line.split('|')[-1].strip() == 'importlib.metadata':
            break    # the entry script's `from importlib.metadata import distribution`
    else:
        p.kill()
        pytest.fail(f'{name}: importlib.metadata never imported')
    assert seen and seen[-1].split('|')[-1].strip() == 'importlib.metadata', ''.join(seen)
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        pytest.fail(f'{name} did not end on SIGINT')
    err = ''.join(seen) + err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err[-2000:]
    assert p.returncode in (-signal.SIGINT, 0), (p.returncode, err[-2000:])


def test_the_two_packages_carry_the_same_entry_script_guard():
    """Each package's setup.py must stand alone (a package is released alone), so each holds
    a copy of entry_scripts.py: the copies stay identical."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    a, b = (open(os.path.join(root, pkg, 'entry_scripts.py')).read()
            for pkg in ('auv_depth_control', 'auv_plant_sim'))
    assert a == b

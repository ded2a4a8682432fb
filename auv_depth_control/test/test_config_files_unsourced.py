"""find_config without a sourced ROS environment (auv_depth_control.parameters.files).

With ament_index_python importable but AMENT_PREFIX_PATH unset, the ament lookup raises
OSError (EnvironmentError); find_config must fall back to the source tree, as documented, so
that the pure-core tests run without a build (it raised instead). Each package's files come
from that package's own folder: the controller's from auv_depth_control/config; the
simulator's from auv_plant_sim/config when that package is on the path, and not at all when
it is not (the controller alone).
"""

import json
import os
import subprocess
import sys

import auv_depth_control

HERE = os.path.dirname(os.path.realpath(auv_depth_control.__file__))
PKG = os.path.dirname(HERE)                                   # auv_depth_control/ (package)
SIM = os.path.join(os.path.dirname(PKG), 'auv_plant_sim')     # its sibling in a checkout
CODE = """
import json, sys
from auv_depth_control.parameters.files import find_config
out = {}
for name in sys.argv[1:]:
    try:
        out[name] = find_config(name)
    except FileNotFoundError as e:
        out[name] = 'missing: ' + str(e)
print(json.dumps(out))
"""


def _find(pythonpath, *names):
    env = {k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH',
                                                            'AUV_CONFIG_DIR')}
    env['PYTHONPATH'] = os.pathsep.join(pythonpath)
    out = subprocess.run([sys.executable, '-c', CODE, *names], env=env, capture_output=True,
                         text=True, check=True, cwd='/')
    return json.loads(out.stdout)


def test_unsourced_checkout_finds_each_package_config_in_its_folder():
    found = _find([PKG, SIM], 'autopilot.yaml', 'paper.yaml', 'plant_sim.yaml')
    assert found['autopilot.yaml'] == os.path.join(PKG, 'config', 'autopilot.yaml')
    for name in ('paper.yaml', 'plant_sim.yaml'):
        assert found[name] == os.path.join(SIM, 'config', name), found


def test_controller_alone_does_not_find_the_simulator_files():
    found = _find([PKG], 'autopilot.yaml', 'paper.yaml')
    assert os.path.isfile(found['autopilot.yaml'])
    assert found['paper.yaml'].startswith('missing: paper.yaml not found in: '), found

"""find_config without a sourced ROS environment (auv_depth_control.parameters.files).

With ament_index_python importable but AMENT_PREFIX_PATH unset, the ament lookup raises
OSError (EnvironmentError); find_config must fall back to the source tree, as documented, so
that the pure-core tests run without a build (it raised instead).
"""

import json
import os
import subprocess
import sys

import auv_depth_control

HERE = os.path.dirname(os.path.realpath(auv_depth_control.__file__))


def test_unsourced_checkout_finds_the_source_tree_config():
    env = {k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH',
                                                            'AUV_CONFIG_DIR')}
    env['PYTHONPATH'] = os.path.dirname(HERE)
    code = ('import json; from auv_depth_control.parameters.files import find_config; '
            'print(json.dumps(find_config("paper.yaml")))')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True, cwd='/')
    path = json.loads(out.stdout)
    assert os.path.isfile(path) and path.endswith(os.path.join('config', 'paper.yaml'))

"""Each package installs its own parameter files into its own share/config and they are found
there; a release of auv_depth_control alone has what the controller needs and nothing of the
simulator.

Families:
- controller released alone: a plain (copies) and a --symlink-install (links) ``colcon build``
  of auv_depth_control only, started from an unrelated directory into a temporary build and
  install base: share/auv_depth_control/config holds autopilot.yaml (the depth_controller,
  setpoint and nav_adapter blocks) and vehicles/ (the per-vehicle controller overlays), no
  block or file of the simulator. Run
  from yet another directory with only that install and the messages on the path (auv_plant_sim
  neither installed nor importable), ``find_config`` answers from the install's share, the
  simulator's files are not found (FileNotFoundError naming where it looked), and the
  controller, setpoint and nav_adapter nodes start from the installed file with every value of
  it.
- no package points outside itself: neither package folder has a link to outside it; the
  checkout's top-level config/ is only links into the packages' config folders.
- this workspace: its (symlink-install) build has each package's files in that package's share
  and nowhere else, and ``find_config`` answers from those shares before the source tree.
"""

import glob
import json
import os
import subprocess
import sys

import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE_CONFIGS = {
    pkg: sorted(os.path.basename(p)
                for p in glob.glob(os.path.join(REPO, pkg, 'config', '*.yaml')))
    for pkg in ('auv_depth_control', 'auv_plant_sim')}
VEHICLE_FILES = sorted(os.path.basename(p) for p in glob.glob(
    os.path.join(REPO, 'auv_depth_control', 'config', 'vehicles', '*.yaml')))
CONTROLLER_NODES = {'depth_controller', 'setpoint', 'nav_adapter'}
COLCON = [sys.executable, '-c', 'import sys, colcon_core.command as c; sys.exit(c.main())']
ALONE = """
import importlib.util, json, sys
from auv_depth_control.parameters import files
out = {'module': files.__file__, 'plant_sim_importable':
       importlib.util.find_spec('auv_plant_sim') is not None,
       'found': files.find_config('autopilot.yaml'), 'missing': {}}
for name in ('plant_sim.yaml', 'sim_lockstep.yaml', 'paper.yaml'):
    try:
        out['missing'][name] = 'found: ' + files.find_config(name)
    except FileNotFoundError as e:
        out['missing'][name] = str(e)
import rclpy
from rclpy.context import Context
from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.nav_adapter_node import NavAdapterNode
from auv_depth_control.setpoint_node import SetpointNode
ctx = Context()
rclpy.init(context=ctx, domain_id=int(sys.argv[1]))
args = ['--ros-args', '--params-file', out['found']]
out['values'] = {}
for name, cls in (('depth_controller', DepthControllerNode), ('setpoint', SetpointNode),
                  ('nav_adapter', NavAdapterNode)):
    node = cls(context=ctx, cli_args=args)
    out['values'][name] = {k: node.get_parameter(k).value for k in node.params.values}
    node.destroy_node()
out['loaded'] = sorted(m for m in sys.modules if m.split('.')[0] == 'auv_plant_sim')
rclpy.shutdown(context=ctx)
print(json.dumps(out))
"""


def _blocks(path):
    with open(path) as f:
        doc = yaml.safe_load(f)
    return {key.split('/')[-1]: block['ros__parameters'] for key, block in doc.items()}


def _env_without_this_workspace(**extra):
    """The environment with neither of the workspace's Python packages reachable."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('AUV_CONFIG_DIR', 'PYTHONPATH', 'COLCON_PREFIX_PATH')}
    for var in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env[var] = os.pathsep.join(
            p for p in os.environ.get(var, '').split(os.pathsep)
            if p and 'auv_depth_control' not in p and 'auv_plant_sim' not in p)
    env.update(extra)
    return env


@pytest.mark.parametrize('symlink', [False, True], ids=['plain', 'symlink'])
def test_controller_released_alone_has_its_config_and_nothing_of_the_simulator(
        tmp_path, symlink, domain_id):
    """colcon build of auv_depth_control alone from an unrelated cwd; its share/config is the
    controller's autopilot.yaml (and vehicles/) only, found there and loaded by the nodes,
    without the simulator."""
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    r = subprocess.run(
        COLCON + ['--log-base', str(tmp_path / 'log'), 'build',
                  '--base-paths', os.path.join(REPO, 'auv_depth_control'),
                  '--build-base', str(tmp_path / 'build'),
                  '--install-base', str(tmp_path / 'install')]
        + (['--symlink-install'] if symlink else []),
        cwd=elsewhere, env=_env_without_this_workspace(), capture_output=True, text=True,
        timeout=180)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    share = tmp_path / 'install' / 'auv_depth_control' / 'share' / 'auv_depth_control' / 'config'
    installed = sorted(os.listdir(share))
    assert installed == ['autopilot.yaml', 'vehicles'], installed
    assert PACKAGE_CONFIGS['auv_depth_control'] == ['autopilot.yaml']
    # The per-vehicle overlays (depth_controller blocks only) in config/vehicles.
    assert sorted(os.listdir(share / 'vehicles')) == VEHICLE_FILES
    f = share / 'autopilot.yaml'
    assert f.is_symlink() == symlink, f'{f}: not installed as expected'
    blocks = _blocks(f)
    assert set(blocks) == CONTROLLER_NODES, f'{f}: {sorted(blocks)}'
    from auv_plant_sim.params import PLANT_PARAMS  # (the test's process has both packages)
    plant_names = {s.name for s in PLANT_PARAMS}
    for node, block in blocks.items():
        assert not plant_names & set(block), (node, sorted(plant_names & set(block)))

    # As a user would: source the install's local_setup, then run from elsewhere, with the
    # workspace's messages (a dependency, released on its own) and nothing of the simulator.
    other = tmp_path / 'unrelated'
    other.mkdir()
    msgs = glob.glob(os.path.join(REPO, 'install', 'auv_interfaces', 'lib', 'python3*',
                                  'site-packages'))
    assert msgs, 'no built auv_interfaces in the workspace (run scripts/setup.sh)'
    ament = os.path.join(REPO, 'install', 'auv_interfaces')
    env = _env_without_this_workspace(PYTHONPATH=msgs[0])
    env['AMENT_PREFIX_PATH'] = ament + os.pathsep + env['AMENT_PREFIX_PATH']
    script = (f'source {tmp_path / "install" / "local_setup.bash"} && '
              f'exec {sys.executable} -c "$0" "$@"')
    r = subprocess.run(['bash', '-c', script, ALONE, str(domain_id)], cwd=other, env=env,
                       capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    # The package imported is the temporary install's (a symlink install: its build folder).
    assert out['module'].startswith(str(tmp_path / ('build' if symlink else 'install'))), out
    assert out['plant_sim_importable'] is False and out['loaded'] == [], out
    assert out['found'] == str(f)
    for name, why in out['missing'].items():
        assert why.startswith(f'{name} not found in: ') and str(share) in why, (name, why)
    for node in CONTROLLER_NODES:
        assert out['values'][node] == blocks[node], node


def test_no_package_points_outside_itself():
    """No link in a package folder leads out of it; config/ at the top only links into the
    packages' config folders (a checkout's short paths), each file to its one package."""
    for pkg in ('auv_interfaces', 'auv_depth_control', 'auv_plant_sim'):
        root = os.path.realpath(os.path.join(REPO, pkg))
        for dirpath, dirnames, filenames in os.walk(os.path.join(REPO, pkg)):
            dirnames[:] = [d for d in dirnames if d != '__pycache__']
            for name in dirnames + filenames:
                path = os.path.join(dirpath, name)
                if os.path.islink(path):
                    target = os.path.realpath(path)
                    assert target.startswith(root + os.sep), f'{path} -> {target}'
    top = os.path.join(REPO, 'config')
    owners = {}
    for name in sorted(os.listdir(top)):
        path = os.path.join(top, name)
        assert os.path.islink(path), f'{path}: a file of its own (belongs in a package)'
        target = os.path.realpath(path)
        pkg = os.path.relpath(target, REPO).split(os.sep)[0]
        assert os.path.dirname(target) == os.path.join(REPO, pkg, 'config'), (path, target)
        owners[name] = pkg
    assert owners == {n: p for p, names in PACKAGE_CONFIGS.items() for n in names}
    assert not set(PACKAGE_CONFIGS['auv_depth_control']) & set(PACKAGE_CONFIGS['auv_plant_sim'])
    # The simulator's side: its plant defaults and the lockstep overlay, none in the controller.
    assert {'plant_sim.yaml', 'sim_lockstep.yaml', 'paper.yaml'} <= set(
        PACKAGE_CONFIGS['auv_plant_sim'])
    for name in PACKAGE_CONFIGS['auv_depth_control']:
        assert 'plant_sim' not in _blocks(os.path.join(REPO, 'auv_depth_control', 'config',
                                                       name)), name


def test_workspace_install_has_each_package_files_in_its_share():
    """In this workspace's (symlink-install) build, find_config answers from each package's
    share, and each share holds exactly its package's files."""
    from ament_index_python.packages import get_package_share_directory

    from auv_depth_control.parameters.files import find_config
    env_dir = os.environ.pop('AUV_CONFIG_DIR', None)
    try:
        for pkg, names in PACKAGE_CONFIGS.items():
            share = os.path.join(get_package_share_directory(pkg), 'config')
            present = sorted(n for n in os.listdir(share)
                             if os.path.isfile(os.path.join(share, n)))
            assert present == names, (pkg, present)
            for name in names:
                assert find_config(name) == os.path.join(share, name)
                assert os.path.samefile(find_config(name),
                                        os.path.join(REPO, pkg, 'config', name))
    finally:
        if env_dir is not None:
            os.environ['AUV_CONFIG_DIR'] = env_dir

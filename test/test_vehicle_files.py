"""The per-vehicle controller overlays (auv_depth_control/config/vehicles/<vehicle>.yaml) are
parameter files like the others: checked as the node checks its files, only the keys that
differ from autopilot.yaml, installed, and loaded by the node after autopilot.yaml.

Families:
- every vehicle file: one depth_controller block in ``node_name: ros__parameters:`` form,
  every key in the schema, every value accepted by the node's file check and different from
  autopilot.yaml's (an overlay, not a copy), a header comment that says how to verify it;
  a copy with a value out of bounds is refused with one line naming the file and parameter.
- the REMUS 100's file: the inner speed table on (and nothing else: the de-rating floor
  min_inner_scale stays 0, measured worse at 1.5 m/s); the controller node started from
  autopilot.yaml + it runs the scheduled inner loop (and without it, not); the studies read
  it (``--params-file``), a bad one refused.
- installed: this workspace's share has the vehicle files, found by
  ``find_config('vehicles/<name>')``.
"""

import glob
import os

from ament_index_python.packages import get_package_share_directory
import pytest
from ros_helpers import AUTOPILOT_YAML, params_args, REPO
import yaml

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters import controller
from auv_depth_control.parameters.files import find_config
from auv_depth_control.parameters.schema import check_params_file
from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies import envelope_remus

VEHICLES = os.path.join(REPO, 'auv_depth_control', 'config', 'vehicles')
FILES = sorted(glob.glob(os.path.join(VEHICLES, '*.yaml')))
REMUS = os.path.join(VEHICLES, 'remus100.yaml')


def _blocks(path):
    with open(path) as f:
        doc = yaml.safe_load(f)
    return {key.split('/')[-1]: block for key, block in doc.items()}


def _block(path):
    doc = _blocks(path)
    assert set(doc) == {'depth_controller'}, (path, sorted(doc))
    assert set(doc['depth_controller']) == {'ros__parameters'}, path
    return doc['depth_controller']['ros__parameters']


def test_there_is_a_remus_file():
    assert REMUS in FILES, FILES


@pytest.mark.parametrize('path', FILES, ids=os.path.basename)
def test_a_vehicle_file_is_a_checked_overlay_of_autopilot_yaml(path, tmp_path):
    block = _block(path)
    assert block, f'{path}: empty'
    checked = check_params_file(path, 'depth_controller', controller.NODE_PARAMS)
    assert checked == block
    defaults = _block_of(AUTOPILOT_YAML, 'depth_controller')
    same = {k: v for k, v in block.items() if defaults[k] == v}
    assert not same, f'{path}: sets what autopilot.yaml already has: {same}'
    with open(path) as f:
        text = f.read()
    header = text.split('/**/depth_controller:')[0]
    assert header.strip().startswith('#') and 'Verify' in header and '--params-file' in header
    # The node's file check refuses a broken copy with one line naming file and parameter.
    name = next(iter(block))
    bad_value = ['a', 1]   # a mixed list: no parameter's type
    bad = tmp_path / os.path.basename(path)
    bad.write_text(yaml.safe_dump({'/**/depth_controller': {'ros__parameters': dict(
        block, **{name: bad_value})}}))
    with pytest.raises(ConfigError, match=f'{os.path.basename(path)}: {name}') as e:
        check_params_file(str(bad), 'depth_controller', controller.NODE_PARAMS)
    assert '\n' not in str(e.value)


def _block_of(path, node):
    return _blocks(path)[node]['ros__parameters']


def test_remus_file_switches_the_schedule_on():
    block = _block(REMUS)
    assert block == {'inner_pid.schedule.enabled': True}
    assert _block_of(AUTOPILOT_YAML, 'depth_controller')['inner_pid.schedule.enabled'] is False


def test_the_node_started_with_the_remus_file_runs_the_scheduled_inner_loop(ros_context):
    for files, scheduled, floor in (((AUTOPILOT_YAML,), False, 0.0),
                                    ((AUTOPILOT_YAML, REMUS), True, 0.0)):
        node = DepthControllerNode(context=ros_context, cli_args=params_args(*files))
        try:
            assert node.get_parameter('inner_pid.schedule.enabled').value is scheduled
            assert node.autopilot.ctrl.config.inner_scheduled is scheduled, files
            assert node.supervisor.config.min_inner_scale == floor, files
            # Everything the file does not set stays autopilot.yaml's.
            rest = {k: v for k, v in _block_of(AUTOPILOT_YAML, 'depth_controller').items()
                    if k not in _block(REMUS)}
            assert {k: node.params.values[k] for k in rest} == rest
        finally:
            node.destroy_node()


def test_the_studies_read_the_vehicle_file_and_refuse_a_bad_one(tmp_path, capsys):
    assert ar.vehicle_overrides([REMUS]) == _block(REMUS)
    bad = tmp_path / 'remus100.yaml'
    bad.write_text('depth_controller:\n  ros__parameters:\n'
                   '    actuator_monitor.min_inner_scale: 2.0\n')
    assert envelope_remus.main(['--params-file', str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'actuator_monitor.min_inner_scale' in err, err
    assert ar.main(['--envelope', '--params-file', str(bad)]) == 2


def test_installed_vehicle_files_are_found():
    share = os.path.join(get_package_share_directory('auv_depth_control'), 'config', 'vehicles')
    env_dir = os.environ.pop('AUV_CONFIG_DIR', None)
    try:
        for path in FILES:
            name = os.path.basename(path)
            assert find_config(f'vehicles/{name}') == os.path.join(share, name)
            assert os.path.samefile(find_config(f'vehicles/{name}'), path)
    finally:
        if env_dir is not None:
            os.environ['AUV_CONFIG_DIR'] = env_dir

"""One schema, checked: the node schemas, the shipped YAML files, the README and the nodes'
declared parameters agree, before and after a runtime change.

Families:
- generated files: autopilot.yaml (auv_depth_control: the controller side), plant_sim.yaml
  (auv_plant_sim: the simulator side) and the parameter reference are what the schemas render;
  each package's file holds only its own package's nodes.
- paper configuration: config/paper.yaml sets every parameter of every node (frozen values),
  except those added after it froze (controller.PAPER_UNSET), whose defaults it ran with.
- declared parameters: each node declares exactly its schema, with the YAML's values, and
  its view of the values follows an accepted runtime change and ignores a refused one.
"""

import os
import subprocess
import sys

from rclpy.parameter import Parameter
from ros_helpers import AUTOPILOT_YAML, CONFIG, params_args, PLANT_YAML, REPO
import yaml

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.nav_adapter_node import NavAdapterNode
from auv_depth_control.parameters import controller, nav_adapter, setpoint
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.params import PLANT_PARAMS
from auv_plant_sim.plant_sim_node import PlantSimNode

SCHEMAS = {'plant_sim': PLANT_PARAMS, 'depth_controller': controller.NODE_PARAMS,
           'setpoint': setpoint.NODE_PARAMS, 'nav_adapter': nav_adapter.NODE_PARAMS}
NODES = {'plant_sim': PlantSimNode, 'depth_controller': DepthControllerNode,
         'setpoint': SetpointNode, 'nav_adapter': NavAdapterNode}


def _blocks(*paths):
    out = {}
    for path in paths:
        with open(path) as f:
            doc = yaml.safe_load(f)
        out.update({key.split('/')[-1]: block['ros__parameters'] for key, block in doc.items()})
    return out


def test_generated_files_are_up_to_date():
    """tools/generate_params.py --check: the YAML and the README equal the schemas' rendering."""
    r = subprocess.run([sys.executable, os.path.join(REPO, 'tools', 'generate_params.py'),
                        '--check'], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_each_package_ships_only_its_own_nodes():
    """autopilot.yaml (auv_depth_control) holds the controller side, plant_sim.yaml
    (auv_plant_sim) the simulator's; both are the packages' own files, not links out."""
    ctrl = os.path.join(REPO, 'auv_depth_control', 'config', 'autopilot.yaml')
    plant = os.path.join(REPO, 'auv_plant_sim', 'config', 'plant_sim.yaml')
    assert set(_blocks(ctrl)) == {'depth_controller', 'setpoint', 'nav_adapter'}
    assert set(_blocks(plant)) == {'plant_sim'}
    assert os.path.realpath(AUTOPILOT_YAML) == ctrl and os.path.realpath(PLANT_YAML) == plant


def test_shipped_defaults_equal_the_schema_defaults():
    """Every parameter in autopilot.yaml + plant_sim.yaml, each with its schema default, and
    nothing else."""
    blocks = _blocks(AUTOPILOT_YAML, PLANT_YAML)
    for node, specs in SCHEMAS.items():
        want = {s.name: (list(s.default) if isinstance(s.default, tuple) else s.default)
                for s in specs}
        assert blocks[node] == want, node


def test_paper_yaml_sets_every_parameter():
    """config/paper.yaml is complete, so the paper's numbers never follow the defaults."""
    blocks = _blocks(os.path.join(CONFIG, 'paper.yaml'))
    unset = set(controller.PAPER_UNSET)
    for node, specs in SCHEMAS.items():
        assert set(blocks[node]) == {s.name for s in specs} - unset, node
    # Each parameter the frozen file leaves unset exists, and defaults to the paper's form.
    specs = {s.name: s for s in controller.NODE_PARAMS}
    for name in unset:
        assert specs[name].default == 'measurement', name


def test_nodes_declare_their_schema_and_follow_changes(ros_context):
    """Declared names = schema names; values = YAML; params.values tracks accepted changes."""
    blocks = _blocks(AUTOPILOT_YAML, PLANT_YAML)
    for name, cls in NODES.items():
        node = cls(context=ros_context, cli_args=params_args(AUTOPILOT_YAML, PLANT_YAML))
        try:
            # rclpy's own: use_sim_time, start_type_description_service
            declared = {n for n in node._parameters
                        if n not in ('use_sim_time', 'start_type_description_service')}
            assert declared == {s.name for s in SCHEMAS[name]}, name
            assert {n: node.get_parameter(n).value for n in declared} == blocks[name]
            assert node.params.values == blocks[name]
            if name == 'depth_controller':
                ok = node.set_parameters([Parameter('fuzzy.e_gain', value=1.5)])[0]
                assert ok.successful
                assert node.params.values['fuzzy.e_gain'] == 1.5
                assert node.autopilot.ctrl.config.e_gain == 1.5
                bad = node.set_parameters([Parameter('fuzzy.e_gain', value=-1.0)])[0]
                assert not bad.successful and 'fuzzy.e_gain' in bad.reason
                assert node.get_parameter('fuzzy.e_gain').value == 1.5
                assert node.params.values['fuzzy.e_gain'] == 1.5
                assert node.autopilot.ctrl.config.e_gain == 1.5
            if name == 'setpoint':
                ok = node.set_parameters([Parameter('sine.amplitude', value=2.0)])[0]
                assert ok.successful and node.generator.config.sine_amplitude == 2.0
                assert node.params.values['sine.amplitude'] == 2.0
        finally:
            node.destroy_node()

"""Parameters of the controller node: the YAML loads, bad changes are refused whole, the old
values stay in force, good changes take effect without a bump, a bad file stops the node.
"""

import os
import subprocess

from ament_index_python.packages import get_package_prefix
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from ros_helpers import AUTOPILOT_YAML, params_args, PLANT_YAML, wait_for
import yaml

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.plant_sim_node import PlantSimNode


@pytest.fixture
def controller(ros_context, executor):
    node = DepthControllerNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    executor.add_node(node)
    return node


def test_yaml_loads_into_every_node(ros_context, executor):
    """Every parameter in the shipped autopilot.yaml and plant_sim.yaml is what the node
    holds after start."""
    doc = {}
    for path in (AUTOPILOT_YAML, PLANT_YAML):
        with open(path) as f:
            doc.update(yaml.safe_load(f))
    for cls, name in ((PlantSimNode, 'plant_sim'), (DepthControllerNode, 'depth_controller'),
                      (SetpointNode, 'setpoint')):
        node = cls(context=ros_context, cli_args=params_args(AUTOPILOT_YAML, PLANT_YAML))
        for key, value in doc['/**/' + name]['ros__parameters'].items():
            assert node.get_parameter(key).value == value, (name, key)
        assert node.params.values == {k: node.get_parameter(k).value
                                      for k in node.params.values}
        node.destroy_node()


BAD_CHANGES = [
    # (class of error, parameters, words expected in the reason)
    ('wrong type', [Parameter('lead.alpha', value='0.1')], 'type'),
    ('out of range', [Parameter('pitch_limit', value=3.0)], 'pitch_limit'),
    ('lead alpha >= 1', [Parameter('lead.alpha', value=0.9999999)], 'lead.alpha'),
    ('unknown mode', [Parameter('mode', value='bang_bang')], 'mode'),
    ('non-increasing MF points',
     [Parameter('fuzzy.e.points', value=[-4.0, -2.0, -4.0, -2.0, 0.0, 2.0, 0.0, -2.0, 0.0, 2.0,
                                         4.0, 2.0, 4.0])], 'non-decreasing'),
    ('gap in the universe',
     [Parameter('fuzzy.e.points', value=[-4.0, -3.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 0.0,
                                         2.0, 4.0, 3.0, 4.0])], 'gap'),
    ('rule names an unknown label',
     [Parameter('fuzzy.rules', value=['NVB NB NM NS Z', 'NB NM NS Z PS', 'NM NS Z PS PM',
                                      'NS Z PS PM PB', 'Z PS PM PB HUGE'])], 'HUGE'),
    ('wrong rule table shape', [Parameter('fuzzy.rules', value=['Z Z Z'])], 'rules'),
    ('labels and types disagree',
     [Parameter('fuzzy.e.labels', value=['N', 'Z', 'P'])], 'fuzzy.e'),
    ('negative time constant', [Parameter('lead.time_constant', value=-1.0)], 'time_constant'),
    ('read-only', [Parameter('rate_hz', value=10.0)], 'read-only'),
    ('failsafe beyond the actuator limit', [Parameter('failsafe.delta_s', value=0.5)],
     'failsafe.delta_s'),
]


@pytest.mark.parametrize('what,params,words', BAD_CHANGES, ids=[c[0] for c in BAD_CHANGES])
def test_bad_change_is_refused_and_old_value_kept(controller, what, params, words):
    """A bad runtime change is refused with its reason; parameters and controller unchanged."""
    before = {p.name: controller.get_parameter(p.name).value for p in params}
    config_before = controller.autopilot.ctrl.config
    results = controller.set_parameters(params)
    assert not any(r.successful for r in results), what
    reason = ' '.join(r.reason for r in results)
    assert words.lower() in reason.lower(), reason
    for name, value in before.items():
        assert controller.get_parameter(name).value == value
    assert controller.autopilot.ctrl.config is config_before


def test_atomic_multi_parameter_change_is_validated_as_a_whole(controller):
    """Labels and points changed together in one call are accepted as a consistent set."""
    res = controller.set_parameters_atomically([
        Parameter('fuzzy.e.labels', value=['N', 'Z', 'P']),
        Parameter('fuzzy.e.types', value=['left_shoulder', 'triangle', 'right_shoulder']),
        Parameter('fuzzy.e.points', value=[-4.0, 0.0, -4.0, 0.0, 4.0, 0.0, 4.0]),
        Parameter('fuzzy.rules', value=['NVB NB NM NS Z', 'NM NS Z PS PM',
                                         'Z PS PM PB PVB'])])
    assert res.successful, res.reason
    assert controller.autopilot.ctrl.config.fuzzy['e']['labels'] == ['N', 'Z', 'P']


def test_change_over_the_parameter_service(ros_context, executor, controller):
    """Through the real /set_parameters service: a bad value is refused, a good one applies."""
    client = AsyncParameterClient(controller, 'depth_controller')
    assert client.wait_for_services(timeout_sec=5.0)
    fut = client.set_parameters([Parameter('lead.alpha', value=1.5)])
    assert wait_for(fut.done, 5.0, executor)
    assert not fut.result().results[0].successful
    fut = client.set_parameters([Parameter('lead.gain', value=1.1)])
    assert wait_for(fut.done, 5.0, executor)
    assert fut.result().results[0].successful
    assert controller.autopilot.ctrl.config.lead.gain == 1.1
    # 1.5 / alpha 0.4 = 3.75: beyond lead.max_hf_gain 3, refused with the reason; 1.1 stays.
    fut = client.set_parameters([Parameter('lead.gain', value=1.5)])
    assert wait_for(fut.done, 5.0, executor)
    res = fut.result().results[0]
    assert not res.successful and 'max_hf_gain' in res.reason
    assert controller.autopilot.ctrl.config.lead.gain == 1.1


def _run(exe, pkg, args):
    path = os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)
    return subprocess.run([path] + args, capture_output=True, text=True, timeout=30)


@pytest.mark.parametrize('param,value,words', [
    ('lead.alpha', "'fast'", 'lead.alpha'),
    ('fuzzy.e.points', '[-4.0, -2.0, 0.0]', 'fuzzy.e.points'),
    ('mode', 'bang_bang', 'mode'),
    ('inner_pid.kp', '-1.0', 'inner_pid.kp'),
])
def test_bad_yaml_stops_the_node_with_one_line(tmp_path, domain_id, param, value, words):
    """A bad parameter file stops depth_controller at start: exit 2, one line naming it.

    (The file is given alone: when two files set the same parameter with different types,
    rcl keeps the first file's type without a word, so the bad value would not arrive.)"""
    f = tmp_path / 'bad.yaml'
    f.write_text(f'depth_controller:\n  ros__parameters:\n    {param}: {value}\n')
    r = _run('depth_controller', 'auv_depth_control',
             params_args(str(f)))
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if 'bad parameter' in ln]
    assert len(lines) == 1 and words in lines[0], r.stderr

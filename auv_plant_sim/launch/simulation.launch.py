"""The simulated vehicle: plant_sim, depth_controller and setpoint, optionally the recorder.

    ros2 launch auv_plant_sim simulation.launch.py                       # wall clock, for ever
    ros2 launch auv_plant_sim simulation.launch.py clock:=sim duration:=60 record:=true \
        bag:=out/run1                                                    # lockstep, recorded

Arguments (``ros2 launch auv_plant_sim simulation.launch.py --show-args``):
  params_file  the parameter file of every node (default: the shipped defaults, the
               controller's autopilot.yaml (share/auv_depth_control/config) and the
               simulator's plant_sim.yaml (share/auv_plant_sim/config))
  extra_params a second file loaded after it ('' = none; e.g. an overlay such as
               paper_favourable.yaml over params_file:=.../paper.yaml)
  clock        wall (real time) | sim (the plant owns /clock: deterministic lockstep, adds
               the shipped sim_lockstep.yaml)
  use_sim_time '' (follow clock) | true | false
  mode         the controller's outer loop ('' = the file's): pid | fuzzy | fuzzy_lead
  duration     the plant's sim.duration in s ('' = the file's; 0 runs for ever); the launch
               ends when the plant does
  namespace    namespace of every node (topics are relative: <namespace>/state, ...)
  record       true: also run the recorder (lossless in clock:=sim), bag: its directory;
               the run's parameter files are stored in <bag>/run_params/ (replay_check reads them)
When the plant ends (its duration is done), the whole launch shuts down.
"""

import os
import shutil
import time

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit, OnProcessIO
from launch.events import Shutdown
from launch_ros.actions import Node
import yaml

from auv_depth_control.parameters.files import find_config

ARGS = (
    ('params_file', '', 'parameter file of every node (default: the shipped autopilot.yaml '
                        'of auv_depth_control and plant_sim.yaml of auv_plant_sim)'),
    ('extra_params', '', 'a second parameter file loaded after params_file'),
    ('clock', 'wall', 'wall | sim (deterministic lockstep, adds sim_lockstep.yaml)'),
    ('use_sim_time', '', "'' (follow clock) | true | false"),
    ('mode', '', "controller outer loop: pid | fuzzy | fuzzy_lead ('' = the file's)"),
    ('duration', '', "the plant's sim.duration, s ('' = the file's, 0 = for ever)"),
    ('namespace', '', 'namespace of every node'),
    ('record', 'false', 'true: also run the recorder'),
    ('bag', '', "the recorder's bag directory ('' = its default name)"),
)


def _store_run_params(bag, files, ctrl_overrides):
    if not os.path.isdir(bag):
        return []
    d = os.path.join(bag, 'run_params')
    os.makedirs(d, exist_ok=True)
    for i, f in enumerate(files):
        shutil.copyfile(f, os.path.join(d, f'{i:02d}_{os.path.basename(f)}'))
    if ctrl_overrides:
        with open(os.path.join(d, f'{len(files):02d}_launch_overrides.yaml'), 'w') as out:
            yaml.safe_dump({'/**/depth_controller': {'ros__parameters': ctrl_overrides}}, out)
    return []


def _after(process, text, action):
    """Start ``action`` once ``process`` has printed ``text`` (its log line), once."""
    started = []

    def on_output(event):
        if not started and text.encode() in event.text:
            started.append(True)
            return [action]
        return None

    return RegisterEventHandler(OnProcessIO(target_action=process, on_stdout=on_output,
                                            on_stderr=on_output))


def _nodes(context):
    a = {name: context.launch_configurations[name] for name, _, _ in ARGS}
    if a['clock'] not in ('wall', 'sim'):
        raise ValueError(f"clock:={a['clock']}: wall or sim")
    if a['record'] not in ('true', 'false'):
        raise ValueError(f"record:={a['record']}: true or false")
    # Each package's own defaults (the controller's, the simulator's), or the user's file.
    files = ([a['params_file']] if a['params_file']
             else [find_config('autopilot.yaml'), find_config('plant_sim.yaml')])
    if a['extra_params']:
        files.append(a['extra_params'])
    sim = a['clock'] == 'sim'
    if sim:
        files.append(find_config('sim_lockstep.yaml'))
    overrides = {}
    if a['use_sim_time']:
        overrides['use_sim_time'] = a['use_sim_time'] == 'true'
    use_sim_time = overrides.get('use_sim_time', sim)
    ctrl = dict(overrides, **({'mode': a['mode']} if a['mode'] else {}))
    plant = dict(overrides, **({'sim.duration': float(a['duration'])} if a['duration'] else {}))
    if sim and a['record'] == 'true':
        plant['sim.wait_for_subscribers'] = 2   # controller + recorder take the state
        # The lockstep waits only for the participants it is told of (relative to the
        # plant's namespace): the recorder, so the bag holds every step.
        plant['sim.recorders'] = 'recorder'
    ns = a['namespace']
    controller = Node(package='auv_depth_control', executable='depth_controller',
                      name='depth_controller', namespace=ns, parameters=files + [ctrl],
                      output='screen')
    nodes = [
        Node(package='auv_depth_control', executable='setpoint', name='setpoint', namespace=ns,
             parameters=files + [overrides], output='screen'),
        controller,
    ]
    plant_node = Node(package='auv_plant_sim', executable='plant_sim', name='plant_sim',
                      namespace=ns, parameters=files + [plant], output='screen')
    if a['record'] == 'true':
        bag = os.path.abspath(a['bag'] or time.strftime('bag_%Y%m%d_%H%M%S'))
        rec = Node(package='auv_depth_control', executable='recorder', name='recorder',
                   namespace=ns, arguments=['-o', bag] + (['--use-sim-time'] if use_sim_time
                                                          else []), output='screen')
        # Lossless from the first step: the recorder starts once the controller is armed (so
        # it matches the controller's publishers before the run starts), the plant once the
        # recorder subscribed (the plant then waits for it to report matched).
        nodes.append(_after(controller, 'active: armed', rec))
        nodes.append(_after(rec, 'recording started', plant_node))
        # The bag knows its run's parameters (replay_check reads them): the files, then the
        # launch's own overrides, as <bag>/run_params/NN_<name> once the bag is closed.
        nodes.append(RegisterEventHandler(OnProcessExit(target_action=rec, on_exit=[
            OpaqueFunction(function=lambda _c: _store_run_params(bag, files, ctrl))])))
    else:
        nodes.append(plant_node)
    nodes.append(RegisterEventHandler(OnProcessExit(
        target_action=plant_node, on_exit=[EmitEvent(event=Shutdown(reason='plant finished'))])))
    return nodes


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=doc)
         for name, default, doc in ARGS] + [OpaqueFunction(function=_nodes)])

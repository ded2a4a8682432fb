"""The experiment tool: any configuration and scenario file through the real nodes, reported.

Families:
- scenario files: a file's scenarios become Scenario objects with the setpoint schema's names
  and defaults; unknown keys, bad values and names that cannot name a bag are refused with the
  scenario and key named.
- the paper job is unchanged: paper_experiment's runs use config/paper.yaml and
  sim_lockstep.yaml from the share directory, the paper scenario, and set the preset and mode.
- end to end: the installed ``experiment`` executable, started from an unrelated directory with
  a --params-file overlay (mode pid, a tighter stern-plane limit) and a scenario file, runs
  plant, controller, setpoint and recorder, and its bag and report show the overlay in force.
"""

import json
import os
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
import pytest
from ros_helpers import REPO
import yaml

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.files import find_config
from auv_plant_sim.studies import experiment
from auv_plant_sim.studies.scenario_files import load_scenarios, scenarios_from_dict
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS

sys.path.insert(0, os.path.join(REPO, 'tools'))
from check_golden import compare, GOLDEN  # noqa: E402

with open(GOLDEN) as f:
    GOLDEN_RUNS = json.load(f)

SCENARIOS = {'scenarios': {'dive_3': {
    'description': '0 -> 3 m', 'duration': 4.0, 'initial_depth': 0.0,
    'setpoint': {'step_times': [0.0], 'step_depths': [3.0], 'max_rate': 1.0},
    'disturbance': {'heave_rate': 0.05, 'heave_rate_start': 2.0}}}}


def test_scenario_file_becomes_scenarios(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(SCENARIOS))
    (sc,) = load_scenarios([str(path)]).values()
    assert (sc.name, sc.duration, sc.kind, sc.description) == ('dive_3', 4.0, 'step', '0 -> 3 m')
    assert sc.setpoint.step_depths == (3.0,) and sc.setpoint.max_rate == 1.0
    assert sc.setpoint.max_depth == 100.0                      # schema default
    assert sc.disturbance.heave_rate == 0.05 and sc.disturbance.output_depth == 0.0


@pytest.mark.parametrize('patch, match', [
    ({'speed': 1.0}, r"dive_3: unknown keys \['speed'\]"),
    ({'setpoint': {'publish_rate_hz': 5.0}}, r'dive_3.setpoint: unknown parameters'),
    ({'setpoint': {'sine.period': -1.0}}, r'dive_3.setpoint.sine.period: .* below'),
    ({'setpoint': {'step_times': [0.0, 1.0]}}, r'dive_3: .*step_depths'),
    ({'disturbance': {'wave': 1.0}}, r'dive_3.disturbance: unknown parameters'),
    ({'kind': 'ramp'}, r'dive_3.kind'),
    ({'duration': 0.0}, r'dive_3: scenario.duration'),
])
def test_bad_scenarios_are_refused_by_name(patch, match):
    d = {k: dict(v) if isinstance(v, dict) else v
         for k, v in SCENARIOS['scenarios']['dive_3'].items()}
    d.update(patch)
    with pytest.raises(ConfigError, match=match):
        scenarios_from_dict({'scenarios': {'dive_3': d}})
    with pytest.raises(ConfigError, match='must be non-empty, without'):
        scenarios_from_dict({'scenarios': {'a__b': {}}})


def test_paper_runs_are_unchanged(monkeypatch):
    """run_one (paper_experiment) = the paper scenario with paper.yaml + sim_lockstep.yaml from
    the share directory, the preset and mode set per run."""
    seen = {}
    monkeypatch.setattr(experiment, 'run_case', lambda *a, **k: seen.update(a=a, k=k))
    experiment.run_one('paper_eq8_9', 'pid', 'sinusoid', '/out', 77, 'sqlite3', 9.0)
    name, sc, files, out, domain, storage, timeout = seen['a']
    assert (name, out, domain, storage, timeout) == \
        ('paper_eq8_9__pid__sinusoid', '/out', 77, 'sqlite3', 9.0)
    assert sc is PAPER_SCENARIOS['sinusoid']
    assert files == [find_config('paper.yaml'), find_config('sim_lockstep.yaml')]
    assert seen['k'] == {'plant': {'model.preset': 'paper_eq8_9'},
                         'controller': {'mode': 'pid'}, 'composed': True, 'launcher': None}


def test_experiment_runs_an_overlay_and_a_scenario_file_through_the_nodes(tmp_path,
                                                                          domain_id):
    cwd = tmp_path / 'elsewhere'
    cwd.mkdir()
    (cwd / 'scen.yaml').write_text(yaml.safe_dump(SCENARIOS))
    (cwd / 'mine.yaml').write_text(yaml.safe_dump({'/**/depth_controller': {
        'ros__parameters': {'mode': 'pid', 'delta_limit': 0.25}}}))
    exe = os.path.join(get_package_prefix('auv_plant_sim'), 'lib', 'auv_plant_sim',
                       'experiment')
    r = subprocess.run([exe, '--params-file', 'mine.yaml', '--scenario-file', 'scen.yaml',
                        '--out', 'out', '--domain-base', str(domain_id), '--timeout', '120',
                        '--ready-timeout', '120'],
                       cwd=cwd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = cwd / 'out'
    (row,) = json.loads((out / 'metrics.json').read_text())
    assert (row['preset'], row['mode'], row['scenario']) == ('table1', 'pid', 'dive_3')
    assert row['samples'] >= 190                     # 4 s at 50 Hz, first to last
    assert 0.0 < row['max_abs_delta_s'] <= 0.25 + 1e-12   # the overlay's limit is in force
    report = (out / 'report.md').read_text()
    assert '| table1 | pid | dive_3 |' in report and str(cwd / 'mine.yaml') in report
    assert (out / 'fig_runs.png').stat().st_size > 0

    from pathlib import Path

    from rosbags.highlevel import AnyReader
    with AnyReader([Path(out / 'bags' / 'table1__pid__dive_3')]) as reader:
        conns = [c for c in reader.connections if c.topic == '/controller_state']
        modes = {reader.deserialize(raw, c.msgtype).mode
                 for c, _, raw in reader.messages(connections=conns)}
    assert modes == {'pid'}


def test_experiment_refuses_an_unknown_scenario(tmp_path, capsys):
    assert experiment.experiment_main(['--scenarios', 'nope', '--out', str(tmp_path)]) == 2
    assert 'unknown scenarios' in capsys.readouterr().err


def test_separate_processes_give_the_paper_run_of_the_composed_one(tmp_path, domain_id):
    """paper_experiment --separate (one process per node, as ros2 run starts them) gives the
    default composed run's metrics, to the digit: the golden ones (test/golden/, written by
    the composed main job and checked against a composed node run by test_paper_golden), so
    the composed 120 s run is not repeated here."""
    exe = os.path.join(get_package_prefix('auv_plant_sim'), 'lib', 'auv_plant_sim',
                       'paper_experiment')
    out = tmp_path / 'separate'
    r = subprocess.run([exe, '--out', str(out), '--modes', 'pid', '--scenarios', 'step_pos',
                        '--no-robustness', '--domain-base', str(domain_id), '--separate'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    got = json.loads((out / 'metrics.json').read_text())
    assert compare(GOLDEN_RUNS, got, runs=[('table1', 'pid', 'step_pos')]) == []

"""The paper configuration reproduces the golden main-job metrics (test/golden/).

Families:
- through the nodes: one paper run (fuzzy_lead, +10 m step) by the main job's own executable,
  three processes and the recorder, its report's metrics equal to the golden ones exactly.
- in process: all 12 runs (3 modes x 4 scenarios) with run_scenario, to 1e-12 relative: the
  node runs take time from the bag stamps (integer ns) and the in-process runs t = k dt, which
  moves the last bit of integrals and crossing times, nothing more.
"""

import json
import math
import os
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
import pytest
from ros_helpers import REPO

from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import paper_controller_config
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, run_scenario, scenario_metrics

sys.path.insert(0, os.path.join(REPO, 'tools'))
from check_golden import compare, GOLDEN  # noqa: E402

with open(GOLDEN) as f:
    GOLDEN_RUNS = json.load(f)


def test_one_paper_run_through_the_nodes_is_golden(tmp_path, domain_id):
    """paper_experiment --modes fuzzy_lead --scenarios step_pos: metrics equal to the digit."""
    exe = os.path.join(get_package_prefix('auv_plant_sim'), 'lib', 'auv_plant_sim',
                       'paper_experiment')
    r = subprocess.run([exe, '--out', str(tmp_path), '--modes', 'fuzzy_lead', '--scenarios',
                        'step_pos', '--no-robustness', '--domain-base', str(domain_id)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    got = json.loads((tmp_path / 'metrics.json').read_text())
    assert compare(GOLDEN_RUNS, got, runs=[('table1', 'fuzzy_lead', 'step_pos')]) == []


@pytest.mark.parametrize('run', GOLDEN_RUNS, ids=lambda e: f'{e["mode"]}-{e["scenario"]}')
def test_paper_runs_in_process_match_the_golden_metrics(run):
    """run_scenario on config/paper.yaml: every golden number to 1e-12 relative."""
    sc = PAPER_SCENARIOS[run['scenario']]
    s = run_scenario(sc, paper_controller_config(mode=run['mode']),
                     model_from_preset(run['preset']))
    m = scenario_metrics(sc, s)
    for name, v in run.items():
        if name in ('preset', 'mode', 'scenario', 'samples'):
            continue
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(m[name]), name
        else:
            assert m[name] == pytest.approx(v, rel=1e-12, abs=1e-12), name

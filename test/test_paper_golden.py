"""The paper configuration reproduces the golden main-job metrics (test/golden/), to the digit.

Families:
- through the nodes: one paper run (fuzzy_lead, +10 m step) by the main job's own executable,
  its report's metrics equal to the golden ones and to the lockstep path's exactly (so the
  lockstep path below stands for the nodes, checked at every test run).
- lockstep path, every run: the 12 runs (3 modes x 4 scenarios) on ``studies.simulate`` (the
  nodes' lockstep loop in one process, from the main job's parameter files), the series read
  back as the report reads a bag, every metric equal to the golden one exactly (NaN == NaN).
  This is what the main job's metrics.json holds; a change of any last digit fails here.
- in process (run_scenario, t = k dt instead of the stamps): every golden number to 1e-12
  relative, the loose check of the core alone.

The golden numbers depend on the floating-point kernels of the machine (BLAS and LAPACK in the
plant's discretization and the sinusoid fit): see test/golden/README.md.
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
from check_golden import compare, GOLDEN, GOLDENS, kernel_class, lockstep_metrics  # noqa: E402

# The golden file of this CPU's kernel class (test/golden/README.md); on a class without one,
# the exact checks skip with the reason and the 1e-12 checks use the original file.
with open(GOLDEN or GOLDENS['avx512']) as f:
    GOLDEN_RUNS = json.load(f)
EXACT = pytest.mark.skipif(GOLDEN is None, reason=f'no golden metrics recorded for the '
                           f'floating-point kernel class {kernel_class()} of this CPU')
KEYS = [(e['preset'], e['mode'], e['scenario']) for e in GOLDEN_RUNS]


def test_one_paper_run_through_the_nodes_is_golden(tmp_path, domain_id):
    """paper_experiment --modes fuzzy_lead --scenarios step_pos: metrics equal to the digit,
    to the golden file and to the lockstep path."""
    exe = os.path.join(get_package_prefix('auv_plant_sim'), 'lib', 'auv_plant_sim',
                       'paper_experiment')
    r = subprocess.run([exe, '--out', str(tmp_path), '--modes', 'fuzzy_lead', '--scenarios',
                        'step_pos', '--no-robustness', '--domain-base', str(domain_id)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    got = json.loads((tmp_path / 'metrics.json').read_text())
    key = ('table1', 'fuzzy_lead', 'step_pos')
    lockstep = lockstep_metrics([key[1:]], key[0])
    assert compare(lockstep, got, runs=[key]) == []
    if GOLDEN is not None:
        assert compare(GOLDEN_RUNS, got, runs=[key]) == []


@EXACT
def test_every_paper_run_on_the_lockstep_path_is_golden_to_the_digit():
    """The 12 runs on the lockstep loop in one process: every metric exactly the golden one."""
    got = []
    for preset in sorted({k[0] for k in KEYS}):
        got += lockstep_metrics([k[1:] for k in KEYS if k[0] == preset], preset)
    diffs = compare(GOLDEN_RUNS, got, runs=KEYS)
    assert diffs == [], f'{len(diffs)} differences from the golden metrics:\n' + '\n'.join(diffs)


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


def test_the_two_golden_files_differ_only_where_the_kernels_do():
    """The AVX2 file equals the original in every number but the 14 of the two sinusoid runs
    (every metric) and fuzzy step_neg's rise time, and those within 1e-12 relative."""
    a, b = (json.loads(GOLDENS[k].read_text()) for k in ('avx512', 'avx2'))
    assert [[e[k] for k in ('preset', 'mode', 'scenario')] for e in a] == \
        [[e[k] for k in ('preset', 'mode', 'scenario')] for e in b]
    differ = set()
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k, v in x.items():
            if v == y[k] or (isinstance(v, float) and math.isnan(v) and math.isnan(y[k])):
                continue
            assert y[k] == pytest.approx(v, rel=1e-12), (x['mode'], x['scenario'], k)
            differ.add((x['mode'], x['scenario'], k))
    assert {m for m, sc, _ in differ if sc == 'sinusoid'} == {'pid', 'fuzzy_lead'}
    assert {(m, sc) for m, sc, _ in differ if sc != 'sinusoid'} == {('fuzzy', 'step_neg')}
    assert len(differ) == 14

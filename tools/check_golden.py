#!/usr/bin/env python3
"""Compare a main-job metrics.json with the golden one, to the last digit.

    python tools/check_golden.py out/paper/metrics.json [--golden test/golden/paper_metrics.json]
    python tools/check_golden.py --lockstep [--golden ...]

``--lockstep`` computes the 12 runs itself instead of reading a metrics.json: each run on
``studies.simulate`` (the nodes' simulation-time lockstep loop in one process, from the same
parameter files the main job gives the nodes), its series stamped and read back as the report
reads a bag (``lockstep_metrics``). That path gives the main job's metrics.json to the last
digit (test/test_paper_golden.py checks it against a run through the nodes) in about a second
of CPU per run.

The golden file holds the metrics of the paper experiment (scripts/run_paper.sh, every mode x
scenario on table1 through the real nodes) as they were before the layout and vehicle-grade
changes; the paper configuration (config/paper.yaml) must keep reproducing them exactly.
Exit 0 when every run and every number is equal (NaN equals NaN), 1 otherwise (listing each
difference), 2 when a file cannot be read.
"""

import argparse
import json
import math
from pathlib import Path
import sys

GOLDEN_DIR = Path(__file__).resolve().parents[1] / 'test' / 'golden'
# The golden metrics per class of floating-point kernels (test/golden/README.md: the plant's
# discretization and the sinusoid fit go through OpenBLAS/LAPACK, whose kernels are chosen per
# CPU, and differ in the last digits): the AVX-512 file is the original one (Intel Xeon,
# 2026-12-13), the AVX2 one was recorded on an AMD EPYC (AVX2 + FMA) on 2026-12-17, where
# every other number equals the original.
GOLDENS = {'avx512': GOLDEN_DIR / 'paper_metrics.json',
           'avx2': GOLDEN_DIR / 'paper_metrics.avx2.json'}
KEY = ('preset', 'mode', 'scenario')
__all__ = ['compare', 'GOLDEN', 'GOLDENS', 'kernel_class', 'lockstep_metrics', 'lockstep_run',
           'main']


def kernel_class():
    """'avx512' (OpenBLAS's SkylakeX kernels), 'avx2' (AVX2 and FMA: Haswell/Zen kernels)
    or 'generic', from numpy's view of the CPU."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as f
    except ImportError:   # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as f
    if f.get('AVX512F') and f.get('AVX512_SKX'):
        return 'avx512'
    if f.get('AVX2') and f.get('FMA3'):
        return 'avx2'
    return 'generic'


# The golden file of this machine's kernel class (None: no golden file was recorded for it;
# the checks then compare with the original file and say so).
GOLDEN = GOLDENS.get(kernel_class())


def compare(golden, got, runs=None):
    """List of differences between two metrics lists (runs matched by preset/mode/scenario);
    ``runs`` limits the comparison to those (preset, mode, scenario) keys."""
    want = {tuple(e[k] for k in KEY): e for e in golden}
    have = {tuple(e[k] for k in KEY): e for e in got}
    keys = set(want) if runs is None else set(runs)
    diffs = [f'{"/".join(k)}: missing' for k in sorted(keys - set(have))]
    for k in sorted(keys & set(have)):
        for name, v in want[k].items():
            if name in KEY or name == 'bag':
                continue
            w = have[k].get(name, '<missing>')
            same = (v == w) or (isinstance(v, float) and isinstance(w, float)
                                and math.isnan(v) and math.isnan(w))
            if not same:
                diffs.append(f'{"/".join(k)} {name}: golden {v!r}, got {w!r}')
    return diffs


def _read_back(t):
    """A plant time as the report reads it from the bag: the node stamps t to the integer
    nanosecond, read_run takes sec + nanosec * 1e-9 rounded to the microsecond."""
    ns = int(round(t * 1e9))
    return round(ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9, 6)


def lockstep_run(mode, scenario, preset='table1', workdir=None):
    """The series of one paper run as ``report.read_run`` gets them from its bag, computed on
    ``studies.simulate`` with the main job's parameter files (``paper_params_files``) and the
    run file ``experiment.run_case`` writes for it."""
    import tempfile

    import numpy as np
    import yaml

    from auv_plant_sim.studies.experiment import paper_params_files
    from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, scenario_parameters
    from auv_plant_sim.studies.simulate import load_parameters, simulate
    params = scenario_parameters(PAPER_SCENARIOS[scenario])
    params['plant_sim']['model.preset'] = preset
    params['depth_controller'] = {'mode': mode}
    with tempfile.TemporaryDirectory(dir=workdir) as d:
        path = Path(d) / f'{preset}__{mode}__{scenario}.yaml'
        path.write_text(yaml.safe_dump({n: {'ros__parameters': v} for n, v in params.items()}))
        series, _ = simulate(load_parameters(paper_params_files() + [str(path)]))
    s = {k: series[k] for k in ('depth', 'depth_rate', 'pitch', 'delta_s', 'depth_setpoint',
                                'depth_setpoint_rate')}
    s['t'] = np.array([_read_back(t) for t in series['t']])
    return s


def lockstep_metrics(runs=None, preset='table1'):
    """Metric rows (as metrics.json holds them, without ``bag``) of ``runs`` ((mode, scenario)
    pairs; default every mode x paper scenario), each from ``lockstep_run`` through the
    report's own ``run_metrics``."""
    from auv_depth_control.dual_loop import MODES
    from auv_plant_sim.studies.report import run_metrics
    from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS
    runs = [(m, sc) for m in MODES for sc in PAPER_SCENARIOS] if runs is None else runs
    rows = []
    for mode, sc in runs:
        s = lockstep_run(mode, sc, preset)
        rows.append({'preset': preset, 'mode': mode, 'scenario': sc,
                     'samples': int(len(s['t'])), **run_metrics(sc, s)})
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('metrics', nargs='?',
                   help='metrics.json written by paper_experiment / report')
    p.add_argument('--lockstep', action='store_true',
                   help='compute the runs on the lockstep loop in one process instead')
    p.add_argument('--golden', default=None,
                   help='golden metrics (default: the file of the kernel class of this CPU, '
                   f'{kernel_class()}: test/golden/README.md)')
    args = p.parse_args(argv)
    if args.golden is None:
        if GOLDEN is None:
            print(f'check_golden: no golden metrics for the kernel class {kernel_class()}; '
                  'comparing with the original (AVX-512) file: expect last-digit differences',
                  file=sys.stderr)
        args.golden = str(GOLDEN or GOLDENS['avx512'])
    if (args.metrics is None) == (not args.lockstep):
        p.error('give a metrics.json or --lockstep (one of them)')
    try:
        golden = json.loads(Path(args.golden).read_text())
        if args.lockstep:
            got = []
            for preset in sorted({e['preset'] for e in golden}):
                got += lockstep_metrics([(e['mode'], e['scenario']) for e in golden
                                         if e['preset'] == preset], preset)
        else:
            got = json.loads(Path(args.metrics).read_text())
    except (OSError, ValueError) as e:
        print(f'check_golden: {e}', file=sys.stderr)
        return 2
    diffs = compare(golden, got)
    for d in diffs:
        print(d)
    print(f'check_golden: {len(golden)} runs, {len(diffs)} differences')
    return 1 if diffs else 0


if __name__ == '__main__':
    sys.exit(main())

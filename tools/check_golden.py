#!/usr/bin/env python3
"""Compare a main-job metrics.json with the golden one, to the last digit.

    python tools/check_golden.py out/paper/metrics.json [--golden test/golden/paper_metrics.json]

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

GOLDEN = Path(__file__).resolve().parents[1] / 'test' / 'golden' / 'paper_metrics.json'
KEY = ('preset', 'mode', 'scenario')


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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('metrics', help='metrics.json written by paper_experiment / report')
    p.add_argument('--golden', default=str(GOLDEN))
    args = p.parse_args(argv)
    try:
        golden = json.loads(Path(args.golden).read_text())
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

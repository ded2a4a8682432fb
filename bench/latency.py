#!/usr/bin/env python3
"""Benchmark: the wall-clock latencies the tests no longer bound (real rclpy, DDS, processes).

The fault and hostile-input tests check behaviour (it happens, in order, counted, judged on the
nodes' own stamps) with timeouts that only catch a hang, and print the times they observe; a
wall-clock figure depends on the machine's load and belongs here. This script runs those tests
``--runs`` times (pytest ``-s``, pytest-repeat), takes the figures they print and reports the
median, min and max of each next to the bound the test used to assert (now a reference, not a
pass/fail). The machine facts and the load head the output: a figure measured beside other work
is inflated; compare with a peer measured in the same run (the storm's quiet window).

    source scripts/env.sh
    python bench/latency.py                  # every group, 3 runs (about 6 min idle)
    python bench/latency.py --runs 5 --only watchdog,sigint --json latency.json

Exit status 0 when every figure was found at least once (a figure that never printed means
its test failed or changed: see the pytest output, kept with ``--verbose``).
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys

from _common import machine_facts, print_facts

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# group -> (pytest arguments, [(figure, regex, unit, former bound in the tests)])
# A regex's first group is a label part (or empty), its last the value; searched anywhere in a
# line (pytest -q -s puts its progress characters in front of the tests' prints).
GROUPS = {
    'watchdog': (['test/test_watchdog.py'], [
        ('stale {} -> safe command received',
         r'((?:state|setpoint) stopped, trigger \w+): safe command received (\d+) ms',
         'ms', '<= 300 + period + 100 (timer 420, event 450)'),
    ]),
    'sigint': (['test/test_bag_faults.py::test_sigint_stops_the_recorder_at_once'], [
        ('recorder SIGINT -> exit', r'()SIGINT -> exit 0 in ([\d.]+) s', 's', '< 0.5'),
    ]),
    'flood': (['test/test_reliability.py', '-k', 'flood'], [
        ('flood, {}: largest gap between command stamps', r'(trigger \w+): \d+ duplicate '
         r'samples.*largest gap ([\d.]+) ms', 'ms', '< 250 (on arrival; now < 500 on stamps)'),
    ]),
    'storm': (['test/test_reliability.py', '-k', 'storm'], [
        ('parameter storm: largest gap between command stamps', r'()storm of \d+ in '
         r'[\d.]+ s: .*largest gap between their stamps ([\d.]+) ms', 'ms',
         '< 100 (on arrival, 1000 requests; now < 500 on stamps)'),
        ('same run, no storm: largest gap', r'()storm of .*quiet window: largest gap '
         r'([\d.]+) ms', 'ms', '(peer)'),
        ('storm duration', r'()storm of \d+ in ([\d.]+) s', 's', '-'),
    ]),
    'inputs': (['test/test_reliability.py', '-k',
                'huge or future or stopped_loop or second_source'], [
        ('1e6-element array refused', r'()1e6-element array refused in ([\d.]+) ms', 'ms',
         '< 20'),
        ('future stamp ({}) -> next good sample', r'(max_future [\d.]+): next good sample '
         r'accepted (\d+) ms', 'ms', '< 300'),
        ('stopped clock -> ERROR in diagnostics', r'()stopped loop reported after ([\d.]+) s',
         's', '< 3 (wait)'),
        ('second source on state -> ERROR', r'()two sources reported after ([\d.]+) s', 's',
         '< 3 (wait)'),
    ]),
    'liveness': (['test/test_source_liveness.py'], [
        ('second live state source detected', r'()second live source detected ([\d.]+) s',
         's', '<= 1'),
        ('plant: two controllers noticed', r'()two controllers noticed after ([\d.]+) s', 's',
         '<= 1'),
        ('plant kill -9, restart: first state -> control', r'()kill -9 of the plant.*control '
         r'resumed ([\d.]+) s after it', 's', '<= SOURCE_WINDOW + 1 = 2'),
        ('plant kill -9, restart -> control', r'()kill -9 of the plant.*\(([\d.]+) s after '
         r'the restart', 's', 'README: 0.6-4'),
    ]),
    'process': (['test/test_process_faults.py'], [
        ('{} kill -9 -> safe command decided',
         r'(plant|setpoint|controller) killed: safe command decided (\d+) ms',
         'ms', '<= 570 + the lateness of the deciding tick'),
        ('{} restart -> control resumed',
         r'(plant|setpoint|controller) restarted: control resumed ([\d.]+) s', 's',
         '-'),
    ]),
}


def run_group(name, runs, verbose):
    args, figures = GROUPS[name]
    cmd = [sys.executable, '-m', 'pytest', '-q', '-s', '-p', 'no:cacheprovider', '-p', 'repeat',
           '--count', str(runs), *args]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    if verbose or proc.returncode != 0:
        tail = out if verbose else out[-3000:]
        print(f'--- pytest {name}: exit {proc.returncode}\n{tail}', file=sys.stderr)
    found = {}
    for label, regex, unit, bound in figures:
        rx = re.compile(regex)
        for line in out.splitlines():
            m = rx.search(line.strip())
            if m:
                key = label.format(m.group(1)) if '{}' in label else label
                found.setdefault(key, (unit, bound, []))[2].append(float(m.groups()[-1]))
    return found, proc.returncode


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='runs of each test (default 3)')
    ap.add_argument('--only', default='', help=f'comma-separated groups of {list(GROUPS)}')
    ap.add_argument('--json', help='write the figures to this file')
    ap.add_argument('--verbose', action='store_true', help='print the whole pytest output')
    a = ap.parse_args()
    groups = [g for g in a.only.split(',') if g] or list(GROUPS)
    unknown = set(groups) - set(GROUPS)
    if unknown:
        ap.error(f'unknown groups {sorted(unknown)}; known: {list(GROUPS)}')
    facts = machine_facts()
    print_facts(facts)
    rows, failed, results = [], [], {}
    for g in groups:
        found, code = run_group(g, a.runs, a.verbose)
        if code != 0:
            failed.append(g)
        for key, (unit, bound, vals) in found.items():
            rows.append((g, key, unit, len(vals), statistics.median(vals), min(vals), max(vals),
                         bound))
            results[key] = {'group': g, 'unit': unit, 'values': vals,
                            'median': statistics.median(vals), 'former_bound': bound}
        expected = len(GROUPS[g][1])
        if len({r[1] for r in rows if r[0] == g}) < expected:
            failed.append(g)
    load = os.getloadavg()[0]
    print(f'\n{a.runs} run(s) per test; load (1 min) at the end {load:.1f}\n')
    print('| group | figure | n | median | min | max | former bound in the test |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for g, key, unit, n, med, lo, hi, bound in rows:
        print(f'| {g} | {key} | {n} | {med:g} {unit} | {lo:g} | {hi:g} | {bound} {unit} |')
    if a.json:
        with open(a.json, 'w') as f:
            json.dump({'machine': facts, 'runs': a.runs, 'load_end': load,
                       'figures': results}, f, indent=1)
    if failed:
        print(f'\ngroups with a failed test or a missing figure: {sorted(set(failed))}',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())

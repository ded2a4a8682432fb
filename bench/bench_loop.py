#!/usr/bin/env python3
"""Benchmark: the closed loop of the autopilot core (pure Python, no ROS).

1. One closed-loop step, ``DepthPlanePlant.measure`` + ``DualLoopController.update`` +
   ``DepthPlanePlant.step``, each step timed alone with perf_counter_ns, for the modes
   fuzzy_lead, fuzzy and pid (default controller configuration of each mode, table1 plant,
   100 Hz, a 0 -> 10 m step held for 120 s, so the loop goes through the transient and the
   settled phase). Median and p90 over all steps of several rounds; a second pass times the
   three parts separately. Target: <= 30 us median.
2. A 120 s scenario at 100 Hz control: ``run_scenario(PAPER_SCENARIOS['step_pos'], cfg,
   model, control_rate=100.0)`` (records every series, as by default), wall time median of
   several runs per mode. Target: <= 0.5 s.

A miss (or --profile) prints a cProfile of the path that missed.

    python bench/bench_loop.py [--json out.json] [--quick] [--profile] [--mode pid]
"""

import argparse
import statistics
import sys
import time

from _common import (
    machine_facts,
    NoGC,
    print_facts,
    print_table,
    profile,
    summarize_ns,
    timer_overhead_ns,
    write_json,
)
import numpy as np

from auv_depth_control.dual_loop import DualLoopController, MODES
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import paper_controller_config
from auv_plant_sim.simulator import DepthPlanePlant
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, run_scenario

TARGET_STEP_US = 30.0
TARGET_SCENARIO_S = 0.5
RATE = 100.0
DURATION = 120.0
Z_REF = 10.0


def make_loop(mode, model):
    dt = 1.0 / RATE
    cfg = paper_controller_config(**{'mode': mode})
    return DepthPlanePlant(model, dt, x0=(0.0, 0.0, 0.0)), DualLoopController(cfg, dt)


def time_steps(mode, model, rounds):
    """Per-step samples (ns) of measure + update + step, each step timed alone."""
    pc = time.perf_counter_ns
    n = int(round(DURATION * RATE)) + 1
    samples, round_medians = [], []
    for r in range(rounds + 1):   # round 0 is a warm-up, not counted
        plant, ctrl = make_loop(mode, model)
        measure, update, step = plant.measure, ctrl.update, plant.step
        rs = [0] * n
        with NoGC():
            for k in range(n):
                t0 = pc()
                m = measure()
                step(update(Z_REF, m.depth, m.pitch, 0.0))
                t1 = pc()
                rs[k] = t1 - t0
        if r:
            samples += rs
            round_medians.append(statistics.median(rs) / 1e3)
    st = summarize_ns(samples)
    st.update(rounds=rounds, steps_per_round=n, round_medians_us=round_medians,
              final_depth=plant.state[1])
    return st


def time_parts(mode, model, rounds):
    """Median (us) of measure, update and step timed separately (one more timer call each)."""
    pc = time.perf_counter_ns
    n = int(round(DURATION * RATE)) + 1
    parts = {'measure': [], 'update': [], 'step': []}
    for _ in range(rounds):
        plant, ctrl = make_loop(mode, model)
        measure, update, step = plant.measure, ctrl.update, plant.step
        pm, pu, ps = parts['measure'], parts['update'], parts['step']
        with NoGC():
            for _ in range(n):
                t0 = pc()
                m = measure()
                t1 = pc()
                d = update(Z_REF, m.depth, m.pitch, 0.0)
                t2 = pc()
                step(d)
                t3 = pc()
                pm.append(t1 - t0)
                pu.append(t2 - t1)
                ps.append(t3 - t2)
    return {k: float(np.median(v)) / 1e3 for k, v in parts.items()}


def time_scenario(mode, model, runs):
    cfg = paper_controller_config(**{'mode': mode})
    sc = PAPER_SCENARIOS['step_pos']
    run_scenario(sc, cfg, model, control_rate=RATE)   # warm-up
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter_ns()
        s = run_scenario(sc, cfg, model, control_rate=RATE)
        walls.append((time.perf_counter_ns() - t0) / 1e9)
    steps = len(s['t'])
    return {'runs': runs, 'steps': steps, 'duration_s': sc.duration,
            'median_s': statistics.median(walls), 'min_s': min(walls), 'max_s': max(walls),
            'us_per_step': statistics.median(walls) / steps * 1e6,
            'final_depth': float(s['depth_true'][-1])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--mode', action='append', choices=MODES,
                    help='mode to run (repeatable; default: all)')
    ap.add_argument('--rounds', type=int, default=5, help='rounds of 12001 timed steps')
    ap.add_argument('--runs', type=int, default=11, help='scenario runs per mode')
    ap.add_argument('--quick', action='store_true', help='2 rounds, 3 runs (smoke run)')
    ap.add_argument('--profile', action='store_true', help='cProfile in any case')
    ap.add_argument('--json', metavar='PATH', help="write the results as JSON ('-' = stdout)")
    a = ap.parse_args(argv)
    if a.quick:
        a.rounds, a.runs = 2, 3
    modes = a.mode or list(MODES)

    facts = machine_facts()
    print_facts(facts)
    print(f'plant table1, {RATE:g} Hz, {DURATION:g} s of a 0 -> {Z_REF:g} m step per round; '
          f'timer overhead {timer_overhead_ns():.0f} ns per sample (included)')
    model = model_from_preset('table1')
    results = {'facts': facts, 'settings': vars(a), 'modes': {}}

    step_rows, part_rows, sc_rows = [], [], []
    for mode in modes:
        print(f'timing {mode} ...', file=sys.stderr)
        st = time_steps(mode, model, a.rounds)
        parts = time_parts(mode, model, max(1, a.rounds // 2))
        sc = time_scenario(mode, model, a.runs)
        results['modes'][mode] = {'step': st, 'parts_median_us': parts, 'scenario': sc}
        step_rows.append([mode, st['median_us'], st['p90_us'], st['min_us'],
                          ', '.join(f'{m:.3g}' for m in st['round_medians_us']),
                          st['samples']])
        part_rows.append([mode, parts['measure'], parts['update'], parts['step']])
        sc_rows.append([mode, sc['median_s'], sc['min_s'], sc['max_s'], sc['us_per_step'],
                        sc['steps'], sc['final_depth']])

    print_table(['mode', 'median us', 'p90 us', 'min us', 'round medians us', 'steps'],
                step_rows, title='One closed-loop step (measure + update + step)')
    print_table(['mode', 'measure us', 'update us', 'step us'], part_rows,
                title='Parts of the step, timed separately (medians)')
    print_table(['mode', 'median s', 'min s', 'max s', 'us per step', 'steps',
                 'final depth m'], sc_rows,
                title=f'run_scenario(step_pos, 120 s, control_rate={RATE:g}), {a.runs} runs')

    checks = []
    for mode in modes:
        r = results['modes'][mode]
        checks.append((f'{mode} step median', r['step']['median_us'], TARGET_STEP_US, 'us'))
    for mode in modes:
        r = results['modes'][mode]
        checks.append((f'{mode} scenario median', r['scenario']['median_s'],
                       TARGET_SCENARIO_S, 's'))
    print_table(['target', 'measured', 'limit', 'unit', 'met'],
                [[n, v, lim, u, 'yes' if v <= lim else 'NO'] for n, v, lim, u in checks],
                title='Targets')
    results['targets'] = {n: {'measured': v, 'limit': lim, 'met': v <= lim}
                          for n, v, lim, _ in checks}

    for mode in modes:
        r = results['modes'][mode]
        if a.profile or r['step']['median_us'] > TARGET_STEP_US:
            print(f'\ncProfile: 12001 closed-loop steps, mode {mode}')

            def run(mode=mode):
                plant, ctrl = make_loop(mode, model)
                for _ in range(int(round(DURATION * RATE)) + 1):
                    m = plant.measure()
                    plant.step(ctrl.update(Z_REF, m.depth, m.pitch, 0.0))
            profile(run)
        if a.profile or r['scenario']['median_s'] > TARGET_SCENARIO_S:
            print(f'\ncProfile: run_scenario step_pos, mode {mode}')
            cfg = paper_controller_config(**{'mode': mode})
            profile(lambda: run_scenario(PAPER_SCENARIOS['step_pos'], cfg, model,
                                         control_rate=RATE))

    if a.json:
        write_json(a.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())

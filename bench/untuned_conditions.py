#!/usr/bin/env python3
"""The vehicle configuration under conditions it was not tuned on (a check, not a test).

The acceptance report (``acceptance``) holds the targets on the cases the configuration was
designed against; this runs other seeds, lags, rate limits, step sizes, sensor noise and
REMUS speeds and buoyancy, each as one ``simulate`` run from config/autopilot.yaml, and prints
overshoot, 2 % settling (held to the end), the hold limit cycle (true depth peak-to-peak over
the last 60 s) and actuator activity, for modes pid and fuzzy.

    python bench/untuned_conditions.py        (from the repository root, environment sourced)
"""

import csv
import os
import subprocess
import sys
import tempfile

import numpy as np

from auv_plant_sim.studies.metrics import (
    actuator_activity,
    limit_cycle_metrics,
    settling,
    step_metrics,
)

BASE = ['--params-file', 'config/autopilot.yaml', '--params-file', 'config/sim_lockstep.yaml']
REMUS = ['plant_sim:model.preset:=remus100']


def _speed(u):
    return [f'plant_sim:remus.speed:={u}', f'plant_sim:remus.speed_step_value:={u}']


# name, plant/setpoint overrides, step size (m, from 0), duration (s)
CASES = [
    ('table1 7 m, seed 77, lag 0.15 s, noise 3 cm',
     ['plant_sim:noise.seed:=77', 'plant_sim:actuator.time_constant:=0.15',
      'plant_sim:noise.depth_std:=0.03'], 7.0, 150.0),
    ('table1 25 m, seed 123, lag 0.2 s, plant rate 0.4',
     ['plant_sim:noise.seed:=123', 'plant_sim:actuator.time_constant:=0.2',
      'plant_sim:actuator.rate_limit:=0.4', 'plant_sim:noise.depth_std:=0.02'], 25.0, 200.0),
    ('table1 3 m, seed 9, pitch 2 mrad, rate 5 mrad/s',
     ['plant_sim:noise.seed:=9', 'plant_sim:noise.depth_std:=0.02',
      'plant_sim:noise.pitch_std:=0.002', 'plant_sim:noise.pitch_rate_std:=0.005'],
     3.0, 150.0),
    ('REMUS 1.8 m/s 15 m, seed 5, lag 0.15 s',
     REMUS + _speed(1.8) + ['plant_sim:noise.seed:=5', 'plant_sim:noise.depth_std:=0.02',
                            'plant_sim:actuator.time_constant:=0.15'], 15.0, 200.0),
    ('REMUS 2.2 m/s 8 m, buoyancy +2 N, seed 42',
     REMUS + _speed(2.2) + ['plant_sim:remus.trim.buoyancy_offset:=2.0',
                            'plant_sim:noise.seed:=42', 'plant_sim:noise.depth_std:=0.02'],
     8.0, 200.0),
]


def run(mode, over, step, duration, out):
    ps = over + [f'setpoint:step_depths:=[{step}]', f'depth_controller:mode:={mode}']
    cmd = [sys.executable, '-m', 'auv_plant_sim.studies.simulate'] + BASE
    for p in ps:
        cmd += ['-p', p]
    cmd += ['--out', out, '--duration', str(duration)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ('t', 'depth_true', 'delta_s')}


def main():
    out = os.path.join(tempfile.mkdtemp(), 'run.csv')
    print('| mode | case | overshoot % | settling s | hold p2p m | RMS delta_s rate (last 60 s) '
          'rad/s | max commanded rate rad/s |')
    print('|---|---|---|---|---|---|---|')
    for mode in ('pid', 'fuzzy'):
        for name, over, step, duration in CASES:
            s = run(mode, over, step, duration, out)
            t, z, d = s['t'], s['depth_true'], s['delta_s']
            over_pct = step_metrics(t, z, 0.0, step)['overshoot_pct']
            settle = settling(t, z, 0.0, step)['settling_time']
            p2p = limit_cycle_metrics(t, z, d)['depth_p2p']
            hold = actuator_activity(t, d, delta_limit=0.4, window=60.0)
            whole = actuator_activity(t, d, delta_limit=0.4)
            print(f'| {mode} | {name} | {over_pct:.2f} | {settle:.1f} | {p2p:.4f} | '
                  f'{hold["delta_s_rate_rms"]:.3f} | {whole["max_abs_delta_s_rate"]:.3f} |')


if __name__ == '__main__':
    main()

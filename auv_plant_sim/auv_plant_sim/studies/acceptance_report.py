"""acceptance: the vehicle acceptance report (issues 9 and 13), one command, markdown.

    acceptance [--out docs/acceptance.md] [--jobs 2] [--seed 1] [--quick]

Every run is a ``simulate`` run (the three nodes' lockstep loop in one process: the
controller node's Autopilot, the setpoint node's generator, the plant node's plant) from the
shipped parameter files plus the overrides of its case, so each number can be reproduced
with the ``simulate`` command printed under each table.

Conditions (both issues): stern plane 0.4 rad / 0.5 rad/s / 0.1 s lag, depth noise 0.02 m
std, 50 Hz, no retuning. Controllers: the vehicle configuration (config/autopilot.yaml = the
schema defaults; mode pid is the default, fuzzy beside it) and the paper's two controllers
(config/paper.yaml, fuzzy_lead and pid; on a linear preset other than table1 with the paper's
Ziegler-Nichols gains for that plant, config/zn_<preset>.yaml).

- Issue 9, on ``table1`` and ``paper_eq8_9``: the criteria of issue 9 (the
  same cases, durations and seeds: seed, seed+1, ... per case).
- Issue 13, on ``remus100`` at 1.0, 1.5, 2.0, 2.5 m/s: +10 m step (overshoot <= 2 %, settling
  in the 2 % band until the end <= 40 s), holding 10 m (true-depth peak-to-peak over the last
  60 s <= 3 cm), a constant 0.1 m/s heave from 60 s (|mean offset| after 120 s <= 2 cm), and a
  speed step 1.5 -> 2.5 m/s at 60 s while holding 10 m (peak deviation <= 0.3 m).

Metrics: acceptance.py's helpers (settling that must hold to the end, peak-to-peak, actuator
activity with the first command's jump).
"""

from concurrent.futures import ProcessPoolExecutor
import copy
import functools
import math
import os
import sys
import time

import numpy as np

from auv_depth_control import cli
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PRESETS
from auv_depth_control.parameters.files import find_config
from auv_depth_control.parameters.schema import check_params_file, check_value
from auv_depth_control.progress import Progress
from auv_plant_sim.params import plant_from_params
from auv_plant_sim.remus import plant_for
from auv_plant_sim.studies.acceptance import (
    actuator_activity,
    overshoot_pct,
    peak_to_peak,
    settling_time,
)
from auv_plant_sim.studies.campaign import map_cases, SCHEDULER_ENV
from auv_plant_sim.studies.scenarios import ROBUSTNESS_CASES
from auv_plant_sim.studies.simulate import load_parameters, NODES, simulate

__all__ = ['CONTROLLERS', 'REALISTIC', 'SPEEDS', 'issue9_jobs', 'issue13_jobs', 'run_job',
           'report', 'main', 'ENVELOPE_SPEEDS', 'ENVELOPE_FIN_RATES', 'ENVELOPE_DELAYS',
           'WAVE_PERIODS', 'ENVELOPE_TARGETS', 'envelope_jobs', 'envelope_rows',
           'envelope_report', 'uncontrolled_p2p']

REALISTIC = {'actuator.limit': 0.4, 'actuator.rate_limit': 0.5, 'actuator.time_constant': 0.1,
             'noise.depth_std': 0.02}
SPEEDS = (1.0, 1.5, 2.0, 2.5)
# name: (base parameter file, controller mode)
CONTROLLERS = {'vehicle pid': ('autopilot.yaml', 'pid'),
               'vehicle fuzzy': ('autopilot.yaml', 'fuzzy'),
               'paper fuzzy_lead': ('paper.yaml', 'fuzzy_lead'),
               'paper pid': ('paper.yaml', 'pid')}
RATE_LIMIT = REALISTIC['actuator.rate_limit']


def _files(controller, preset):
    base, _ = CONTROLLERS[controller]
    files = [base]
    if base == 'paper.yaml' and preset not in ('table1', 'remus100'):
        files.append(f'zn_{preset}.yaml')
    return files + ['sim_lockstep.yaml']


def _case(z0, z1, duration, seed, sinusoid=False, **plant):
    """Overrides of one case: {node: {name: value}}."""
    sp = {'profile': 'sinusoid' if sinusoid else 'steps', 'initial_depth': float(z0),
          'step_times': [0.0], 'step_depths': [float(z1)], 'sine.offset': 10.0,
          'sine.amplitude': 5.0, 'sine.period': 60.0, 'max_rate': 0.0}
    pl = dict(REALISTIC, **{'initial.depth': float(z0), 'sim.duration': float(duration),
                            'noise.seed': int(seed)})
    pl.update(plant)
    return {'plant_sim': pl, 'setpoint': sp}


# Extra controller parameters of the vehicle configuration (``acceptance -p``, for proposals);
# set by ``report`` before the jobs are built, empty otherwise.
_VEHICLE_OVERRIDES = {}
# Plant parameters of a vehicle of your own (``acceptance --plant-params-file``): put on every
# job's plant under the case's own overrides (the stated fin, noise, speed and scale win).
_PLANT_OVERRIDES = {}


def _job(controller, preset, case, **plant_extra):
    ov = {node: dict(v) for node, v in case.items()}
    ov['plant_sim'] = dict(_PLANT_OVERRIDES, **ov['plant_sim'])
    ov['plant_sim']['model.preset'] = preset
    ov['plant_sim'].update(plant_extra)
    ov['depth_controller'] = {'mode': CONTROLLERS[controller][1]}
    if controller.startswith('vehicle'):
        ov['depth_controller'].update(_VEHICLE_OVERRIDES)
    return (tuple(_files(controller, preset)), ov)


@functools.lru_cache(maxsize=16)
def _base_values(files):
    """The parsed shipped files (parsing the YAML costs more than a short run)."""
    return load_parameters([find_config(f) for f in files])


def run_job(job):
    """One simulate run: ``(files, overrides)`` -> the series the criteria need."""
    files, ov = job
    values = copy.deepcopy(_base_values(files))
    for node, params in ov.items():
        specs = {s.name: s for s in NODES[node]}
        for name, v in params.items():
            values[node][name] = check_value(specs[name], v)
    s, info = simulate(values)
    keep = ('t', 'depth_true', 'depth_setpoint', 'delta_s', 'pitch_true')
    out = {k: s[k] for k in keep}
    if values['plant_sim']['disturbance.wave_amplitude'] > 0.0:
        out['uncontrolled_p2p'] = uncontrolled_p2p(values['plant_sim'])
    return out


def uncontrolled_p2p(plant_values, window=60.0):
    """Peak-to-peak of the true depth over the last ``window`` s with the stern plane held at
    0 (no control), the same plant, disturbances and duration: the reference of the wave
    criterion."""
    model, actuator, disturbance, noise, x0 = plant_from_params(dict(plant_values))
    period = 1.0 / plant_values['sim.publish_rate_hz']
    plant = plant_for(model, period, actuator, disturbance, noise, x0)
    n = int(round(plant_values['sim.duration'] / period))
    z = np.empty(n + 1)
    z[0] = plant.state[1]
    for k in range(n):
        plant.step(0.0)
        z[k + 1] = plant.state[1]
    return peak_to_peak(np.arange(n + 1) * period, z, window)


def command(job):
    """The simulate command line that reproduces ``job``."""
    files, ov = job

    def fmt(v):
        if isinstance(v, bool):
            return 'true' if v else 'false'
        if isinstance(v, list):
            return "'[" + ', '.join(repr(x) for x in v) + "]'"
        return repr(v) if isinstance(v, float) else str(v)
    base = _base_values(files)
    args = ' '.join(f'--params-file config/{f}' for f in files)
    ps = ' '.join(f'-p {n}:{k}:={fmt(v)}' for n, p in ov.items() for k, v in p.items()
                  if base[n][k] != v)
    return f'simulate {args} {ps} --out run.csv'


# -- issue 9 ----------------------------------------------------------------------------------

def _i9_cases(seed):
    """name -> (case overrides, plant extras) in the issue's order, with their seeds."""
    cases = {
        'step10': _case(0.0, 10.0, 80.0, seed),
        'step1': _case(0.0, 1.0, 60.0, seed + 1),
        'step50': _case(0.0, 50.0, 150.0, seed + 2),
        'sinusoid': _case(10.0, 10.0, 180.0, seed + 3, sinusoid=True),
        'heave': _case(10.0, 10.0, 240.0, seed + 4, **{'disturbance.heave_rate': 0.1,
                                                       'disturbance.heave_rate_start': 60.0}),
        'hold': _case(10.0, 10.0, 180.0, seed + 5),
    }
    out = {k: (v, {}) for k, v in cases.items()}
    for name, f in ROBUSTNESS_CASES.items():
        if name == 'nominal':
            continue
        scale = {f'model.scale.{k}': float(v) for k, v in f.items()}
        out[f'robust_step:{name}'] = (_case(0.0, 10.0, 140.0, seed + 6), scale)
        out[f'robust_sine:{name}'] = (_case(10.0, 10.0, 180.0, seed + 7, sinusoid=True), scale)
    return out


def issue9_jobs(controller, preset, seed=1, robustness=True):
    return {name: _job(controller, preset, case, **extra)
            for name, (case, extra) in _i9_cases(seed).items()
            if robustness or not name.startswith('robust')}


def _rms_after(s, t0):
    m = s['t'] >= t0
    return float(np.sqrt(np.mean((s['depth_setpoint'][m] - s['depth_true'][m]) ** 2)))


def issue9_rows(runs, limit=0.4):
    """Rows (criterion, value, target, ok) from the runs of ``issue9_jobs``."""
    rows = []

    def add(name, value, target, note=''):
        rows.append((name, value, target, math.isfinite(value) and value <= target, note))
    s = runs['step10']
    add('+10 m step: settling (2 %, to the end), s',
        settling_time(s['t'], s['depth_true'], 0.0, 10.0, 0.2), 20.0)
    add('+10 m step: overshoot, %', overshoot_pct(s['t'], s['depth_true'], 0.0, 10.0), 1.0)
    s = runs['step1']
    add('1 m step: settling (3 cm), s', settling_time(s['t'], s['depth_true'], 0.0, 1.0, 0.03),
        15.0)
    add('1 m step: overshoot, %', overshoot_pct(s['t'], s['depth_true'], 0.0, 1.0), 2.0)
    s50 = runs['step50']
    add('0 -> 50 m: overshoot, %', overshoot_pct(s50['t'], s50['depth_true'], 0.0, 50.0), 1.0)
    add('sinusoid: RMS error after 60 s, m', _rms_after(runs['sinusoid'], 60.0), 0.05)
    s = runs['heave']
    m = s['t'] >= 120.0
    add('heave 0.1 m/s: abs mean offset after 120 s, m',
        abs(float(np.mean(s['depth_true'][m] - 10.0))), 0.01)
    add('heave 0.1 m/s: peak deviation, m',
        float(np.max(np.abs(s['depth_true'][s['t'] >= 60.0] - 10.0))), 0.2)
    s = runs['hold']
    add('hold: true depth peak-to-peak last 60 s, m', peak_to_peak(s['t'], s['depth_true']),
        0.03)
    a = actuator_activity(s['t'], s['delta_s'], limit)
    add('hold: RMS delta_s rate, rad/s', a['rms_rate'], 0.1)
    add('hold: saturated, % of the time', 100.0 * a['saturated'], 1.0)
    robust = [k for k in runs if k.startswith('robust_step:')]
    if robust:
        worst = {}
        for k in robust:
            case = k.split(':', 1)[1]
            s = runs[k]
            st = settling_time(s['t'], s['depth_true'], 0.0, 10.0, 0.2)
            vals = {'p2p': peak_to_peak(s['t'], s['depth_true']),
                    'os': overshoot_pct(s['t'], s['depth_true'], 0.0, 10.0),
                    'settle': math.inf if math.isnan(st) else st,
                    'rms': _rms_after(runs[f'robust_sine:{case}'], 60.0)}
            for key, v in vals.items():
                if key not in worst or v >= worst[key][0]:
                    worst[key] = (v, case)
        add('robust: worst step p2p last 60 s, m', worst['p2p'][0], 0.03,
            worst['p2p'][1])
        add('robust: worst step overshoot, %', worst['os'][0], 5.0, worst['os'][1])
        add('robust: worst settling, s', worst['settle'][0], 30.0,
            worst['settle'][1])
        add('robust: worst sinusoid RMS, m', worst['rms'][0], 0.15, worst['rms'][1])
    rows += _actuator_rows(runs.values(), limit)
    return rows


def _actuator_rows(runs, limit):
    acts = [actuator_activity(s['t'], s['delta_s'], limit) for s in runs]
    top, rate = max(a['max_abs'] for a in acts), max(a['max_rate'] for a in acts)
    return [('all runs: max abs delta_s, rad', top, limit, top <= limit + 1e-12, ''),
            ('all runs: max commanded delta_s rate, rad/s', rate, RATE_LIMIT,
             rate <= RATE_LIMIT * (1 + 1e-9), '')]


# -- issue 13 ---------------------------------------------------------------------------------

def issue13_jobs(controller, seed=1):
    jobs = {}
    for i, u in enumerate(SPEEDS):
        sp = {'remus.speed': u, 'remus.speed_step_value': u}
        jobs[f'step10@{u}'] = _job(controller, 'remus100', _case(0.0, 10.0, 120.0, seed + 10 * i),
                                   **sp)
        jobs[f'hold@{u}'] = _job(controller, 'remus100',
                                 _case(10.0, 10.0, 180.0, seed + 10 * i + 1), **sp)
        jobs[f'heave@{u}'] = _job(controller, 'remus100', _case(
            10.0, 10.0, 240.0, seed + 10 * i + 2, **{'disturbance.heave_rate': 0.1,
                                                     'disturbance.heave_rate_start': 60.0}), **sp)
    jobs['speed_step'] = _job(controller, 'remus100', _case(10.0, 10.0, 180.0, seed + 50),
                              **{'remus.speed': 1.5, 'remus.speed_step_time': 60.0,
                                 'remus.speed_step_value': 2.5})
    return jobs


ISSUE13_COLUMNS = (('overshoot, %', 2.0), ('settling, s', 40.0), ('hold p2p, m', 0.03),
                   ('heave abs mean offset, m', 0.02), ('heave peak dev., m', math.inf),
                   ('max abs delta_s, rad', 0.4), ('max rate, rad/s', RATE_LIMIT * (1 + 1e-9)))


def issue13_rows(runs, limit=0.4):
    """{speed: [(value, target, ok) per ISSUE13_COLUMNS]}, speed-step (value, target, ok)."""
    out = {}
    for u in SPEEDS:
        st, ho, hv = runs[f'step10@{u}'], runs[f'hold@{u}'], runs[f'heave@{u}']
        late = hv['t'] >= 120.0
        acts = [actuator_activity(s['t'], s['delta_s'], limit) for s in (st, ho, hv)]
        vals = (overshoot_pct(st['t'], st['depth_true'], 0.0, 10.0),
                settling_time(st['t'], st['depth_true'], 0.0, 10.0, 0.2),
                peak_to_peak(ho['t'], ho['depth_true']),
                abs(float(np.mean(hv['depth_true'][late] - 10.0))),
                float(np.max(np.abs(hv['depth_true'][hv['t'] >= 60.0] - 10.0))),
                max(a['max_abs'] for a in acts), max(a['max_rate'] for a in acts))
        out[u] = [(v, tgt, math.isfinite(v) and v <= tgt)
                  for v, (_, tgt) in zip(vals, ISSUE13_COLUMNS)]
    s = runs['speed_step']
    dev = float(np.max(np.abs(s['depth_true'][s['t'] >= 60.0] - 10.0)))
    return out, (dev, 0.3, dev <= 0.3)


# -- issue 17: across the envelope ------------------------------------------------------------

ENVELOPE_SPEEDS = (0.8, 1.0, 1.5, 2.0, 2.5)   # m/s, the REMUS 100
ENVELOPE_FIN_RATES = (0.5, 0.2)   # rad/s, the plant's stern plane (the controller: 0.5)
ENVELOPE_DELAYS = (0.0, 0.08)     # s, actuator.delay
WAVE_PERIODS = (5.0, 8.0, 15.0)   # s, heave wave of 0.1 m/s amplitude
WAVE_AMPLITUDE = 0.1
# criterion: (target, unit) - upper limits
ENVELOPE_TARGETS = {'overshoot, %': 2.0, 'hold p2p, m': 0.03, 'hold RMS rate, rad/s': 0.1,
                    'max pitch - (pitch_limit + 2 deg), deg': 0.0,
                    'wave: motion / uncontrolled': 1.0}


def _env_plant(preset, u):
    if preset == 'remus100':
        return {'remus.speed': u, 'remus.speed_step_value': u}
    return {}


def envelope_jobs(controller, presets=('remus100', 'table1'), seed=101):
    """{(preset, U, fin rate, delay, case): job}: per speed (table1: its own 3 m/s), fin rate
    and delay a +10 m step (150 s) and a 10 m hold (180 s); per speed and wave period (fin 0.5
    rad/s, no delay) a 10 m hold under the wave (180 s)."""
    jobs = {}
    k = 0
    for preset in presets:
        speeds = ENVELOPE_SPEEDS if preset == 'remus100' else (3.0,)
        for u in speeds:
            sp = _env_plant(preset, u)
            for rate in ENVELOPE_FIN_RATES:
                for delay in ENVELOPE_DELAYS:
                    act = dict(sp, **{'actuator.rate_limit': rate, 'actuator.delay': delay})
                    jobs[(preset, u, rate, delay, 'step')] = _job(
                        controller, preset, _case(0.0, 10.0, 150.0, seed + k), **act)
                    jobs[(preset, u, rate, delay, 'hold')] = _job(
                        controller, preset, _case(10.0, 10.0, 180.0, seed + k + 1), **act)
                    k += 2
            for period in WAVE_PERIODS:
                wave = dict(sp, **{'disturbance.wave_amplitude': WAVE_AMPLITUDE,
                                   'disturbance.wave_period': period})
                jobs[(preset, u, 0.5, 0.0, f'wave{period:g}')] = _job(
                    controller, preset, _case(10.0, 10.0, 180.0, seed + k), **wave)
                k += 1
    return jobs


def envelope_rows(runs, pitch_limit, limit=0.4):
    """{(preset, U, rate, delay): {criterion: (value, ok)}} and {(preset, U, period): (ratio,
    ok, controlled p2p, uncontrolled p2p)} from the runs of ``envelope_jobs``."""
    rows, waves = {}, {}
    lim_deg = math.degrees(pitch_limit) + 2.0
    for key, s in runs.items():
        preset, u, rate, delay, case = key
        if case.startswith('wave'):
            ctrl = peak_to_peak(s['t'], s['depth_true'])
            ratio = ctrl / s['uncontrolled_p2p']
            pitch = math.degrees(float(np.max(np.abs(s['pitch_true']))))
            waves[(preset, u, float(case[4:]))] = (ratio, ratio <= 1.0, ctrl,
                                                   s['uncontrolled_p2p'], pitch,
                                                   pitch <= lim_deg)
            continue
        r = rows.setdefault((preset, u, rate, delay), {})
        pitch = math.degrees(float(np.max(np.abs(s['pitch_true']))))
        r.setdefault('max pitch, deg', (pitch, pitch <= lim_deg))
        if r['max pitch, deg'][0] < pitch:
            r['max pitch, deg'] = (pitch, pitch <= lim_deg)
        if case == 'step':
            v = overshoot_pct(s['t'], s['depth_true'], 0.0, 10.0)
            r['overshoot, %'] = (v, v <= ENVELOPE_TARGETS['overshoot, %'])
        else:
            v = peak_to_peak(s['t'], s['depth_true'])
            r['hold p2p, m'] = (v, v <= ENVELOPE_TARGETS['hold p2p, m'])
            a = actuator_activity(s['t'], s['delta_s'], limit, window=60.0)
            r['hold RMS rate, rad/s'] = (a['rms_rate'],
                                         a['rms_rate'] <= ENVELOPE_TARGETS['hold RMS rate, rad/s'])
    return rows, waves


ENVELOPE_COLUMNS = ('overshoot, %', 'hold p2p, m', 'hold RMS rate, rad/s', 'max pitch, deg')


def envelope_report(seed=101, n_jobs=1, controllers=('vehicle pid', 'vehicle fuzzy'),
                    presets=('remus100', 'table1'), vehicle_overrides=None):
    """The markdown of the issue-17 envelope table and the counts (met, cases).
    ``vehicle_overrides``: {name: value} of depth_controller parameters put on the vehicle
    configuration (``--params-file``/``-p``: every preset's rows; the report says so)."""
    t0 = time.monotonic()
    _VEHICLE_OVERRIDES.clear()
    _VEHICLE_OVERRIDES.update(vehicle_overrides or {})
    jobs = {}
    for c in controllers:
        for key, job in envelope_jobs(c, presets, seed).items():
            jobs[(c,) + key] = job
    runs = _run_all(jobs, n_jobs)
    wall = time.monotonic() - t0
    pitch_limit = _base_values(tuple(_files(controllers[0], presets[0])))[
        'depth_controller']['pitch_limit']
    lim_deg = math.degrees(pitch_limit) + 2.0
    lines = ['# Acceptance across the envelope (issue 17)', '',
             'Generated by `acceptance --envelope` (auv_plant_sim.studies.acceptance_report). '
             'Every run is a `simulate` run from config/autopilot.yaml + config/sim_lockstep.yaml'
             ' (the shipped vehicle configuration, the controller configured for a 0.5 rad/s '
             "fin) with the case's plant overrides: stern plane 0.4 rad, 0.1 s lag, fin rate "
             '0.5 or 0.2 rad/s, `actuator.delay` 0 or 0.08 s, depth noise 0.02 m std, 50 Hz. '
             'REMUS 100 at each speed (surge time constant 5 s), table1 at its own 3 m/s.', '',
             'Targets (upper limits): +10 m step overshoot <= 2 %; hold at 10 m: true-depth '
             'peak-to-peak over the last 60 s <= 0.03 m (no limit cycle) and RMS commanded fin '
             f'rate over the last 60 s <= 0.1 rad/s; actual pitch |theta| <= pitch_limit + 2 deg '
             f'= {lim_deg:.2f} deg over the step and the hold; heave wave 0.1 m/s amplitude, '
             'period 5, 8, 15 s, holding 10 m: true-depth peak-to-peak over the last 60 s at '
             'most 1.0x the same plant with the stern plane held at 0 (uncontrolled).', '',
             f'{len(runs)} runs in {wall:.0f} s wall ({n_jobs} process(es)); seeds from {seed}.'
             + (f' With the vehicle overrides {_VEHICLE_OVERRIDES} on the rows of every preset '
                '(for the REMUS use its vehicle file, '
                'auv_depth_control/config/vehicles/remus100.yaml).'
                if _VEHICLE_OVERRIDES else ''), '']
    total = met = 0
    for c in controllers:
        rows, waves = envelope_rows({k[1:]: v for k, v in runs.items() if k[0] == c},
                                    pitch_limit)
        lines += [f'## {c}', '', '| plant | U, m/s | fin rate, rad/s | delay, s | '
                  + ' | '.join(f'{n} (<= {ENVELOPE_TARGETS[n]:g})' if n in ENVELOPE_TARGETS
                               else f'{n} (<= {lim_deg:.1f})' for n in ENVELOPE_COLUMNS)
                  + ' |', '|---|---|---|---|' + '---|' * len(ENVELOPE_COLUMNS)]
        for (preset, u, rate, delay), r in rows.items():
            cells = []
            for n in ENVELOPE_COLUMNS:
                v, ok = r[n]
                cells.append(_cell(v, ok))
                total += 1
                met += bool(ok)
            lines.append(f'| {preset} | {u:g} | {rate:g} | {delay:g} | ' + ' | '.join(cells)
                         + ' |')
        lines += ['', f'Waves ({c}, fin 0.5 rad/s, no delay): true-depth peak-to-peak over the '
                  'last 60 s, controlled / uncontrolled (target <= 1.0), and the actual pitch.',
                  '', '| plant | U, m/s | period, s | controlled, m | uncontrolled, m | '
                  'ratio (<= 1) | max pitch, deg |', '|---|---|---|---|---|---|---|']
        for (preset, u, period), (ratio, ok, ctrl, unc, pitch, pok) in waves.items():
            lines.append(f'| {preset} | {u:g} | {period:g} | {ctrl:.4g} | {unc:.4g} | '
                         f'{_cell(ratio, ok)} | {_cell(pitch, pok)} |')
            total += 2
            met += bool(ok) + bool(pok)
        lines.append('')
    first = next(iter(jobs))
    lines += [f'**{met} of {total} criteria met.** Reproduce a case, e.g. the first one '
              f'({first}):', '', '    ' + command(jobs[first]), '']
    return '\n'.join(lines), (met, total)


# -- the report -------------------------------------------------------------------------------

def _cell(v, ok, target=None, note=''):
    txt = 'not settled' if isinstance(v, float) and math.isnan(v) else f'{v:.4g}'
    txt += f' ({note})' if note else ''
    if target is not None and math.isinf(target):
        return txt
    return f'{txt} {"pass" if ok else "**FAIL**"}'


def _run_all(jobs, n_jobs, progress=True, scheduler=None):
    """Every job, in order. ``progress``: True (default) a ``progress.Progress`` on stderr
    (bar and ETA on a terminal, lines in a log), None/False silent, or a factory
    total -> Progress; advanced per finished run. With a Dask scheduler (``scheduler`` or
    AUV_DASK_SCHEDULER: h20, studies.campaign) the runs go to its workers, same results."""
    keys = list(jobs)
    if progress is True:
        bar = Progress(len(keys), 'acceptance runs', heartbeat=True)
    else:
        bar = progress(len(keys)) if progress else None

    def done(r):
        if bar is not None:
            bar.advance()
        return r

    try:
        if scheduler is not None or os.environ.get(SCHEDULER_ENV):
            return dict(zip(keys, (done(r) for r in map_cases(
                run_job, [jobs[k] for k in keys], scheduler))))
        if n_jobs <= 1:
            return dict(zip(keys, (done(run_job(jobs[k])) for k in keys)))
        with ProcessPoolExecutor(max_workers=n_jobs) as ex:
            return dict(zip(keys, (done(r) for r in ex.map(run_job, (jobs[k] for k in keys),
                                                          chunksize=2))))
    finally:
        if bar is not None:
            bar.close()


def report(seed=1, n_jobs=2, robustness=True, presets=('table1', 'paper_eq8_9', 'remus100'),
           controllers=tuple(CONTROLLERS), vehicle_overrides=None, progress=True,
           scheduler=None, plant_overrides=None):
    """The markdown report and whether the vehicle default (pid) passes every criterion.
    ``vehicle_overrides``: {name: value} of depth_controller parameters put on the vehicle
    configuration (a proposal; the report then says so). ``plant_overrides``: {name: value}
    of plant_sim parameters put on every plant (a vehicle of your own; the report says so)."""
    t0 = time.monotonic()
    _VEHICLE_OVERRIDES.clear()
    _VEHICLE_OVERRIDES.update(vehicle_overrides or {})
    _PLANT_OVERRIDES.clear()
    _PLANT_OVERRIDES.update(plant_overrides or {})
    jobs = {}
    for preset in presets:
        for c in controllers:
            robust = robustness and c.startswith('vehicle')
            for name, job in issue9_jobs(c, preset, seed, robust).items():
                jobs[('9', preset, c, name)] = job
    for c in controllers if 'remus100' in presets else ():
        for name, job in issue13_jobs(c, seed).items():
            jobs[('13', 'remus100', c, name)] = job
    runs = _run_all(jobs, n_jobs, progress, scheduler)
    wall = time.monotonic() - t0
    lines = ['# Vehicle acceptance report', '',
             'Generated by `acceptance` (auv_plant_sim.studies.acceptance_report); every run is '
             'a `simulate` run (the lockstep loop of the three nodes in one process) from the '
             'shipped parameter files plus the overrides of its case. Conditions: stern plane '
             '0.4 rad / 0.5 rad/s / 0.1 s lag, depth noise 0.02 m std, 50 Hz, no retuning. '
             '"vehicle" = config/autopilot.yaml (the schema defaults; pid is the default '
             'mode); "paper" = config/paper.yaml (with config/zn_<preset>.yaml on linear '
             'presets other than table1). Targets are upper limits; settling means inside '
             'the band until the end of the run ("not settled" otherwise).', '',
             f'{len(runs)} runs in {wall:.0f} s wall ({n_jobs} process(es)); base seed {seed}. '
             + (f'**Proposal, not the shipped configuration**: the vehicle controllers run with '
                f'{_VEHICLE_OVERRIDES}. ' if _VEHICLE_OVERRIDES else '')
             + (f'**A vehicle of your own**: every plant runs with {_PLANT_OVERRIDES} (the '
                'preset names below are the base the case overrides go on). '
                if _PLANT_OVERRIDES else '')
             + 'The commands below run with `ros2 run auv_plant_sim simulate ...` or '
             '`python -m auv_plant_sim.studies.simulate ...` from the repository root.', '']
    ok_default = True
    for preset in (x for x in presets if x != 'remus100'):
        res = {c: issue9_rows({k[3]: v for k, v in runs.items()
                               if k[:3] == ('9', preset, c)}) for c in controllers}
        if preset == 'table1':   # the targets of issue 9 are stated on table1
            ok_default &= all(r[3] for r in res.get('vehicle pid', []))
        lines += [f'## Issue 9 criteria on `{preset}`', '',
                  '| criterion | target | ' + ' | '.join(controllers) + ' |',
                  '|---|---|' + '---|' * len(controllers)]
        for row in res[controllers[0]]:
            cells = []
            for c in controllers:
                r = [x for x in res[c] if x[0] == row[0]]
                cells.append(_cell(r[0][1], r[0][3], note=r[0][4]) if r else 'not run')
            lines.append(f'| {row[0]} | {row[2]:.4g} | ' + ' | '.join(cells) + ' |')
        lines += ['', 'Robustness: worst case over ' + ', '.join(
            k for k in ROBUSTNESS_CASES if k != 'nominal') + ' (the worst case in brackets; '
            "the paper's controllers, which fail the nominal cases, are not run on it). "
            f'Seeds: step10 {seed}, step1 {seed + 1}, step50 '
            f'{seed + 2}, sinusoid {seed + 3}, heave {seed + 4}, hold {seed + 5}, robust step '
            f'{seed + 6}, robust sinusoid {seed + 7}. Reproduce, e.g. the vehicle pid '
            '+10 m step:', '',
            '    ' + command(jobs[('9', preset, controllers[0], 'step10')]), '']
    if 'remus100' not in presets:
        return '\n'.join(lines), ok_default
    lines += ['## Issue 13: the REMUS 100 (nonlinear) across speeds', '',
              'Per speed: +10 m step (120 s), holding 10 m (180 s, peak-to-peak of the true '
              'depth over the last 60 s), constant 0.1 m/s heave from 60 s (240 s; offset = '
              'mean of true depth - 10 m after 120 s; the peak deviation is reported, no '
              'target). Max |delta_s| and rate over the three runs.', '',
              '| controller | U, m/s | ' + ' | '.join(
                  f'{n} (<= {t:.3g})' if math.isfinite(t) else n
                  for n, t in ISSUE13_COLUMNS) + ' |',
              '|---|---|' + '---|' * len(ISSUE13_COLUMNS)]
    steps = {}
    for c in controllers:
        rows, steps[c] = issue13_rows({k[3]: v for k, v in runs.items()
                                       if k[:3] == ('13', 'remus100', c)})
        for u in SPEEDS:
            cells = [_cell(v, ok, tgt) for v, tgt, ok in rows[u]]
            lines.append(f'| {c} | {u:g} | ' + ' | '.join(cells) + ' |')
            if c == 'vehicle pid':
                ok_default &= all(r[2] for r in rows[u])
    lines += ['', 'Speed step 1.5 -> 2.5 m/s at 60 s (surge time constant 5 s) while holding '
              '10 m: peak deviation of the true depth after the step (target <= 0.3 m).', '',
              '| controller | peak deviation, m |', '|---|---|']
    for c in controllers:
        v, _, ok = steps[c]
        lines.append(f'| {c} | {_cell(v, ok)} |')
        if c == 'vehicle pid':
            ok_default &= ok
    seeds13 = ', '.join(f'{u:g} m/s: {seed + 10 * i}..{seed + 10 * i + 2}'
                        for i, u in enumerate(SPEEDS))
    lines += ['', f'Seeds (step, hold, heave): {seeds13}; speed step {seed + 50}. '
              'Reproduce, e.g. the vehicle pid +10 m step at 1.0 m/s:', '',
              '    ' + command(jobs[('13', 'remus100', controllers[0], 'step10@1.0')]), '']
    return '\n'.join(lines), ok_default


def vehicle_overrides(files=(), params=()):
    """{name: value} put on the vehicle controllers: the depth_controller blocks of
    ``files`` (checked as the node checks its files: one line naming the file and parameter)
    in order, then the ``-p`` overrides."""
    over = {}
    for path in files:
        over.update(check_params_file(path, 'depth_controller', NODES['depth_controller']))
    over.update(cli.resolve_overrides(params, {'depth_controller': NODES['depth_controller']},
                                      'depth_controller')['depth_controller'])
    return over


def plant_overrides(files=()):
    """{name: value} put on every plant: the plant_sim blocks of ``files`` in order (checked
    as the node checks its files)."""
    over = {}
    for path in files:
        over.update(check_params_file(path, 'plant_sim', NODES['plant_sim']))
    return over


def add_vehicle_arguments(p):
    """--params-file FILE (repeat) and -p name:=value: what ``vehicle_overrides`` reads
    (acceptance and envelope_remus)."""
    p.add_argument('--params-file', action='append', default=[], type=cli.input_file,
                   metavar='FILE', help='a parameter file whose depth_controller block is put '
                   'on the vehicle configuration (e.g. the overlay `tune` wrote, or a vehicle '
                   'file such as auv_depth_control/config/vehicles/remus100.yaml; repeat; -p '
                   'goes after it)')
    cli.add_override_argument(p, 'a depth_controller parameter of the vehicle configuration, '
                              'to evaluate a proposal')


def main(argv=None):
    p = cli.ArgumentParser(prog='acceptance', description='Vehicle acceptance report '
                           '(issues 9 and 13) as markdown, from simulate runs.')
    p.add_argument('--out', type=cli.output_file,
                   help='also write the markdown here (e.g. docs/acceptance.md)')
    p.add_argument('--jobs', type=cli.integer(1, 256), default=2,
                   help='worker processes (default 2)')
    p.add_argument('--seed', type=cli.integer(0, 2 ** 31 - 100), default=1,
                   help='base noise seed')
    p.add_argument('--quick', action='store_true', help='skip the robustness set')
    p.add_argument('--controllers', nargs='+', choices=list(CONTROLLERS),
                   default=list(CONTROLLERS), metavar='NAME',
                   help=f'subset of: {", ".join(CONTROLLERS)}')
    p.add_argument('--presets', nargs='+', default=['table1', 'paper_eq8_9', 'remus100'],
                   choices=sorted(PRESETS) + ['remus100'],
                   help='plants: the linear presets of the issue-9 tables, remus100 the '
                   'issue-13 REMUS 100 rows (default: all three)')
    add_vehicle_arguments(p)
    p.add_argument('--plant-params-file', action='append', default=[], type=cli.input_file,
                   metavar='FILE', help='a parameter file whose plant_sim block is put on '
                   'every plant (a vehicle of your own: model.source: coefficients, or the '
                   'remus.* of a variant; the cases keep their fin, noise, speed and scales)')
    p.add_argument('--check', action='store_true',
                   help='exit 1 unless the vehicle default (pid) meets every target')
    p.add_argument('--envelope', action='store_true',
                   help='the issue-17 table across the envelope instead (REMUS 0.8-2.5 m/s and '
                   'table1; fin rate 0.5/0.2 rad/s; actuator.delay 0/0.08 s; waves)')
    args = p.parse_args(argv)
    try:
        over = vehicle_overrides(args.params_file, args.params)
        plant = plant_overrides(args.plant_params_file)
    except ConfigError as e:
        return cli.error('acceptance', e)
    if args.envelope:
        text, (met, total) = envelope_report(args.seed + 100, args.jobs, vehicle_overrides=over)
        print(text)
        if args.out:
            with open(args.out, 'w') as f:
                f.write(text + '\n')
        return 1 if args.check and met < total else 0
    text, ok = report(args.seed, args.jobs, not args.quick, tuple(args.presets),
                      tuple(args.controllers), over, plant_overrides=plant)
    print(text)
    if args.out:
        with open(args.out, 'w') as f:
            f.write(text + '\n')
    return 1 if args.check and not ok else 0


if __name__ == '__main__':
    sys.exit(main())

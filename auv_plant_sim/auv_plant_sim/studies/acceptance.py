"""Vehicle acceptance: the targets of issue 9 per controller mode, in process, as a markdown table.

    acceptance [--preset table1] [--modes pid fuzzy] [--seed 1] [--quick]

Conditions: stern plane 0.4 rad / 0.5 rad/s / 0.1 s lag, depth noise 0.02 m std, 50 Hz, the
vehicle configuration (auv_depth_control.vehicle), the plant's true speed measured. The
metrics are computed here (settling that must hold until the end, peak-to-peak over the last
60 s, RMS of the delta_s rate with the first command's jump, saturated fraction); they belong
in metrics.py (see the report of issue 9).
"""

import argparse
from dataclasses import replace
import math
import sys

import numpy as np

from auv_depth_control.model import model_from_preset, PRESETS
from auv_depth_control.parameters.controller import default_controller_config
from auv_depth_control.setpoint import SetpointConfig
from auv_plant_sim.simulator import ActuatorConfig, DisturbanceConfig, NoiseConfig
from auv_plant_sim.studies.scenarios import ROBUSTNESS_CASES, run_scenario, Scenario

__all__ = ['ACTUATOR', 'CASES', 'settling_time', 'peak_to_peak', 'actuator_activity',
           'evaluate', 'run_acceptance', 'main']

ACTUATOR = ActuatorConfig(limit=0.4, rate_limit=0.5, time_constant=0.1)
DEPTH_NOISE = 0.02
RATE = 50.0


def _steps(z0, z1, duration):
    return Scenario(f'{z0}->{z1}', SetpointConfig(initial_depth=z0, step_times=(0.0,),
                                                  step_depths=(z1,)),
                    duration=duration, initial_depth=z0)


CASES = {
    'step10': _steps(0.0, 10.0, 80.0),
    'step1': _steps(0.0, 1.0, 60.0),
    'step50': _steps(0.0, 50.0, 150.0),
    'sinusoid': Scenario('sinusoid', SetpointConfig(profile='sinusoid', sine_offset=10.0,
                                                    sine_amplitude=5.0, sine_period=60.0),
                         duration=180.0, initial_depth=10.0, kind='sinusoid'),
    'heave': replace(_steps(10.0, 10.0, 240.0), name='heave',
                     disturbance=DisturbanceConfig(heave_rate=0.1, heave_rate_start=60.0)),
    'hold': replace(_steps(10.0, 10.0, 180.0), name='hold'),
}


# -- local metrics (to move into metrics.py) ----------------------------------------------------

def settling_time(t, y, y0, y1, band):
    """Time from t[0] after which |y - y1| <= band until the end (band in m); nan if the last
    sample is outside."""
    out = np.abs(y - y1) > band
    if out[-1]:
        return math.nan
    idx = np.nonzero(out)[0]
    return 0.0 if len(idx) == 0 else float(t[idx[-1] + 1] - t[0])


def overshoot_pct(y, y0, y1):
    return max(0.0, float(np.max((y - y0) / (y1 - y0)) - 1.0) * 100.0)


def peak_to_peak(t, y, window=60.0):
    return float(np.ptp(y[t >= t[-1] - window]))


def actuator_activity(t, delta, limit, window=None, prev=0.0):
    """RMS and max of the delta_s rate (the first command's jump from ``prev`` included),
    fraction of samples at the limit; over the last ``window`` s when given."""
    rate = np.diff(np.concatenate([[prev], delta])) / np.diff(np.concatenate([[t[0] - (
        t[1] - t[0])], t]))
    m = np.ones(len(t), bool) if window is None else t >= t[-1] - window
    sat = np.abs(delta[m]) >= limit - 1e-9
    return {'rms_rate': float(np.sqrt(np.mean(rate[m] ** 2))),
            'max_rate': float(np.max(np.abs(rate))), 'max_abs': float(np.max(np.abs(delta))),
            'saturated': float(np.mean(sat))}


# -- evaluation -------------------------------------------------------------------------------

def _run(case, cfg, model, seed, duration=None):
    sc = CASES[case] if duration is None else replace(CASES[case], duration=duration)
    return sc, run_scenario(sc, cfg, model, control_rate=RATE, actuator=ACTUATOR,
                            noise=NoiseConfig(depth_std=DEPTH_NOISE, seed=seed))


def evaluate(cfg, model, seed=1, robustness=True):
    """Rows (target, value, limit, ok) for one configuration."""
    rows = []
    lim = cfg.delta_limit
    acts = []

    def add(name, value, limit, ok=None):
        ok = (value <= limit) if ok is None else ok
        rows.append((name, value, limit, bool(ok) and math.isfinite(value)))

    def actuator(s):
        acts.append(actuator_activity(s['t'], s['delta_s'], lim))

    sc, s = _run('step10', cfg, model, seed)
    actuator(s)
    add('+10 m step: settling (2 %, to the end), s', settling_time(
        s['t'], s['depth_true'], 0.0, 10.0, 0.2), 20.0)
    add('+10 m step: overshoot, %', overshoot_pct(s['depth_true'], 0.0, 10.0), 1.0)
    sc, s = _run('step1', cfg, model, seed + 1)
    actuator(s)
    add('1 m step: settling (3 cm), s', settling_time(s['t'], s['depth_true'], 0.0, 1.0,
                                                       0.03), 15.0)
    add('1 m step: overshoot, %', overshoot_pct(s['depth_true'], 0.0, 1.0), 2.0)
    sc, s = _run('step50', cfg, model, seed + 2)
    actuator(s)
    add('0 -> 50 m: overshoot, %', overshoot_pct(s['depth_true'], 0.0, 50.0), 1.0)
    sc, s = _run('sinusoid', cfg, model, seed + 3)
    actuator(s)
    m = s['t'] >= 60.0
    add('sinusoid: RMS error after 60 s, m', float(np.sqrt(np.mean(
        (s['depth_setpoint'][m] - s['depth_true'][m]) ** 2))), 0.05)
    sc, s = _run('heave', cfg, model, seed + 4)
    actuator(s)
    m = s['t'] >= 120.0
    add('heave 0.1 m/s: |mean offset| after 120 s, m',
        abs(float(np.mean(s['depth_true'][m] - 10.0))), 0.01)
    add('heave 0.1 m/s: peak deviation, m', float(np.max(np.abs(
        s['depth_true'][s['t'] >= 60.0] - 10.0))), 0.2)
    sc, s = _run('hold', cfg, model, seed + 5)
    actuator(s)
    add('hold: true depth peak-to-peak last 60 s, m', peak_to_peak(s['t'], s['depth_true']),
        0.03)
    a = actuator_activity(s['t'], s['delta_s'], lim, window=s['t'][-1])
    add('hold: RMS delta_s rate, rad/s', a['rms_rate'], 0.1)
    add('hold: saturated fraction, %', 100.0 * a['saturated'], 1.0)
    if robustness:
        worst = {'p2p': (0.0, ''), 'os': (0.0, ''), 'settle': (0.0, ''), 'rms': (0.0, '')}
        for case, f in ROBUSTNESS_CASES.items():
            if case == 'nominal':
                continue
            mdl = model.scaled(**f)
            _, s = _run('step10', cfg, mdl, seed + 6, duration=140.0)   # p2p over 80..140 s
            actuator(s)
            st = settling_time(s['t'], s['depth_true'], 0.0, 10.0, 0.2)
            st = math.inf if math.isnan(st) else st
            os_ = overshoot_pct(s['depth_true'], 0.0, 10.0)
            p2p = peak_to_peak(s['t'], s['depth_true'])
            _, s = _run('sinusoid', cfg, mdl, seed + 7)
            actuator(s)
            m = s['t'] >= 60.0
            rms = float(np.sqrt(np.mean((s['depth_setpoint'][m] - s['depth_true'][m]) ** 2)))
            for k, v in (('p2p', p2p), ('os', os_), ('settle', st), ('rms', rms)):
                if v >= worst[k][0]:
                    worst[k] = (v, case)
        add(f'robust: worst step p2p last 60 s, m ({worst["p2p"][1]})', worst['p2p'][0], 0.03)
        add(f'robust: worst step overshoot, % ({worst["os"][1]})', worst['os'][0], 5.0)
        add(f'robust: worst settling, s ({worst["settle"][1]})', worst['settle'][0], 30.0)
        add(f'robust: worst sinusoid RMS, m ({worst["rms"][1]})', worst['rms'][0], 0.15)
    add('all runs: max |delta_s|, rad', max(a['max_abs'] for a in acts), lim + 1e-12)
    add('all runs: max commanded delta_s rate, rad/s', max(a['max_rate'] for a in acts),
        ACTUATOR.rate_limit * (1 + 1e-9))
    return rows


def table(results):
    """Markdown: one column of values per mode."""
    modes = list(results)
    names = [r[0] for r in results[modes[0]]]
    lines = ['| target | limit | ' + ' | '.join(modes) + ' |',
             '|---|---|' + '---|' * len(modes)]
    for i, n in enumerate(names):
        cells = []
        for m in modes:
            _, v, lim, ok = results[m][i]
            cells.append(f'{v:.4g} {"pass" if ok else "FAIL"}')
        lines.append(f'| {n} | {results[modes[0]][i][2]:.4g} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def run_acceptance(preset='table1', modes=('pid', 'fuzzy'), seed=1, robustness=True):
    model = model_from_preset(preset)
    return {m: evaluate(default_controller_config(mode=m), model, seed, robustness) for m in modes}


def main(argv=None):
    p = argparse.ArgumentParser(description='Vehicle acceptance table (issue 9 targets).')
    p.add_argument('--preset', default='table1', choices=sorted(PRESETS))
    p.add_argument('--modes', nargs='+', default=['pid', 'fuzzy'])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--quick', action='store_true', help='skip the robustness set')
    args = p.parse_args(argv)
    res = run_acceptance(args.preset, args.modes, args.seed, not args.quick)
    print(f'## Vehicle acceptance on {args.preset} (stern plane 0.4 rad / 0.5 rad/s / 0.1 s, '
          f'depth noise {DEPTH_NOISE} m, {RATE:g} Hz, seeds {args.seed}..{args.seed + 7})\n')
    print(table(res))
    return 0 if all(r[3] for rows in res.values() for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())

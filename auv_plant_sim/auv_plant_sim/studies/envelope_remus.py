"""envelope_remus: a subset of the issue-17 envelope table (``acceptance --envelope``) on the
REMUS 100, and on ``table1`` (the paper's linear plant), as markdown.

    python -m auv_plant_sim.studies.envelope_remus [--presets remus100 table1]
        [--speeds 1.5 2.0 2.5] [--table1-scales 0.7 1 1.3] [--rates 0.5 0.2]
        [--delays 0 0.08] [--modes pid fuzzy] [--cases step hold] [--params-file FILE ...]
        [-p name:=value ...] [--out docs/acceptance_envelope_remus.md]

table1 is a linear model at 3 m/s: its speed enters only the kinematics z_dot = -U theta
(``model.scale.u``, the forward-speed factor of the issue-9 robustness study; the plant reports
U x factor as the measured speed). Its grid is that factor (``--table1-scales``, default 0.7, 1,
1.3: 2.1, 3.0 and 3.9 m/s), with the same fin rates, delays, cases and targets as the REMUS;
the REMUS speeds 0.8-2.5 m/s would be an extrapolation of a model identified at 3 m/s (its
moment coefficients do not follow U^2), so they are not run on it. Seeds: from 301 on table1
(``acceptance --envelope`` runs table1 at 3 m/s only, on its own seeds).

For the REMUS use its vehicle file (the controller overlay chosen for it: the inner speed
table on, the de-rating floored at 0.5):

    nice -n 10 python -m auv_plant_sim.studies.envelope_remus \
        --params-file auv_depth_control/config/vehicles/remus100.yaml \
        --out docs/acceptance_envelope_remus.md

The same jobs as ``acceptance --envelope`` (``envelope_jobs``: the same cases, durations and
seeds), filtered, run one after the other, judged by ``envelope_rows`` against the same
targets; one row per (speed, fin rate, delay) with the step's overshoot, the hold's true-depth
peak-to-peak and RMS commanded fin rate, the actual pitch, and what the actuator monitor found
(its detections, first time and kind, and the de-rating in force at the end of the hold).
"""

import copy
import math
import sys
import time

from auv_depth_control import cli
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.schema import check_value
from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies.simulate import NODES, simulate

__all__ = ['run_case', 'run', 'main', 'table1_jobs', 'TABLE1_SCALES', 'PRESETS']

PRESETS = ('remus100', 'table1')
TABLE1_SCALES = (0.7, 1.0, 1.3)   # x table1's 3 m/s (model.scale.u)
TABLE1_SPEED = 3.0                 # m/s, table1's forward speed
TABLE1_SEED = 301


def table1_jobs(controller, scales=TABLE1_SCALES, seed=TABLE1_SEED):
    """{('table1', U, fin rate, delay, case): job} over ``scales`` x 3 m/s (model.scale.u),
    the envelope's fin rates and delays, a +10 m step (150 s) and a 10 m hold (180 s), as
    ``acceptance_report.envelope_jobs`` builds them for the REMUS."""
    jobs = {}
    k = 0
    for sc in scales:
        u = round(TABLE1_SPEED * float(sc), 6)
        for rate in ar.ENVELOPE_FIN_RATES:
            for delay in ar.ENVELOPE_DELAYS:
                act = {'actuator.rate_limit': rate, 'actuator.delay': delay,
                       'model.scale.u': float(sc)}
                jobs[('table1', u, rate, delay, 'step')] = ar._job(
                    controller, 'table1', ar._case(0.0, 10.0, 150.0, seed + k), **act)
                jobs[('table1', u, rate, delay, 'hold')] = ar._job(
                    controller, 'table1', ar._case(10.0, 10.0, 180.0, seed + k + 1), **act)
                k += 2
    return jobs


def job_values(job):
    """The nodes' parameter values of one envelope job (its files, then its checked
    overrides)."""
    files, ov = job
    values = copy.deepcopy(ar._base_values(files))
    for node, params in ov.items():
        specs = {s.name: s for s in NODES[node]}
        for name, v in params.items():
            values[node][name] = check_value(specs[name], v)
    return values


def run_case(job):
    """One envelope job: (the series the criteria need, the monitor's info)."""
    values = job_values(job)
    s, info = simulate(values)
    out = {k: s[k] for k in ('t', 'depth_true', 'depth_setpoint', 'delta_s', 'pitch_true')}
    if values['plant_sim']['disturbance.wave_amplitude'] > 0.0:
        out['uncontrolled_p2p'] = ar.uncontrolled_p2p(values['plant_sim'])
    mon = info['monitor']
    return out, mon


def _command(args):
    """The command line that regenerates this output (written into it)."""
    parts = ['python -m auv_plant_sim.studies.envelope_remus',
             '--presets ' + ' '.join(args.presets),
             '--speeds ' + ' '.join(f'{x:g}' for x in args.speeds),
             '--table1-scales ' + ' '.join(f'{x:g}' for x in args.table1_scales),
             '--rates ' + ' '.join(f'{x:g}' for x in args.rates),
             '--delays ' + ' '.join(f'{x:g}' for x in args.delays),
             '--modes ' + ' '.join(args.modes), '--cases ' + ' '.join(args.cases)]
    parts += [f'--params-file {f}' for f in args.params_file]
    parts += [f'-p {x}' for x in args.params]
    if args.out:
        parts.append(f'--out {args.out}')
    return ' '.join(parts)


def run(speeds, rates, delays, modes, cases, overrides=None, progress=sys.stderr,
        command=None, presets=('remus100',), table1_scales=TABLE1_SCALES):
    """The markdown and the counts (met, criteria). ``command``: the command line written at
    the top (how to regenerate it). ``presets``: remus100 (at ``speeds``) and/or table1 (at
    ``table1_scales`` x 3 m/s; wave cases are REMUS-only here)."""
    for preset in presets:
        if preset not in PRESETS:
            raise ConfigError(f'presets: {preset!r} is not one of {PRESETS}')
    ar._VEHICLE_OVERRIDES.clear()
    ar._VEHICLE_OVERRIDES.update(overrides or {})
    t0 = time.monotonic()
    lines, met, total = [], 0, 0
    pitch_limit = ar._base_values(tuple(ar._files('vehicle pid', 'remus100')))[
        'depth_controller']['pitch_limit']
    lim = math.degrees(pitch_limit) + 2.0
    n_runs = 0
    per_preset = {}
    for preset, mode in ((pr, m) for pr in presets for m in modes):
        c = f'vehicle {mode}'
        if preset == 'remus100':
            jobs = {k: j for k, j in ar.envelope_jobs(c, ('remus100',), 101).items()
                    if k[1] in speeds and k[4] in cases and
                    (k[4].startswith('wave') or (k[2] in rates and k[3] in delays))}
        else:
            jobs = {k: j for k, j in table1_jobs(c, table1_scales).items()
                    if k[4] in cases and k[2] in rates and k[3] in delays}
        m0, n0 = met, total
        runs, mons = {}, {}
        for key, job in jobs.items():
            runs[key], mons[key] = run_case(job)
            n_runs += 1
            if progress is not None:
                print(f'envelope_remus: {c} {key} done ({time.monotonic() - t0:.0f} s)',
                      file=progress, flush=True)
        rows, waves = ar.envelope_rows(runs, pitch_limit)
        lines += [f'## {c}, {preset}', '', '| U, m/s | fin rate, rad/s | delay, s | '
                  + ' | '.join(f'{n} (<= {ar.ENVELOPE_TARGETS[n]:g})' if n in
                               ar.ENVELOPE_TARGETS else f'{n} (<= {lim:.1f})'
                               for n in ar.ENVELOPE_COLUMNS)
                  + ' | monitor: step | monitor: hold |', '|---|---|---|'
                  + '---|' * len(ar.ENVELOPE_COLUMNS) + '---|---|']
        for (pr, u, rate, delay), r in rows.items():
            cells = []
            for n in ar.ENVELOPE_COLUMNS:
                if n not in r:
                    cells.append('-')
                    continue
                v, ok = r[n]
                cells.append(ar._cell(v, ok))
                total += 1
                met += bool(ok)
            found = []
            for case in ('step', 'hold'):
                m = mons.get((pr, u, rate, delay, case))
                if m is None:
                    found.append('-')
                    continue
                det = ', '.join(f'{k} {t:.1f} s' for t, k, _, _ in m['detections'][:3])
                found.append(f'{det or "nothing"}; {m["derating"]}')
            lines.append(f'| {u:g} | {rate:g} | {delay:g} | ' + ' | '.join(cells) + ' | '
                         + ' | '.join(found) + ' |')
        if waves:
            lines += ['', '| U, m/s | period, s | controlled, m | uncontrolled, m | ratio (<= 1) '
                      '| max pitch, deg |', '|---|---|---|---|---|---|']
            for (pr, u, period), (ratio, ok, ctrl, unc, pitch, pok) in waves.items():
                lines.append(f'| {u:g} | {period:g} | {ctrl:.4g} | {unc:.4g} | '
                             f'{ar._cell(ratio, ok)} | {ar._cell(pitch, pok)} |')
                total += 2
                met += bool(ok) + bool(pok)
        per_preset[(preset, mode)] = (met - m0, total - n0)
        lines += [f'{c} on {preset}: {met - m0} of {total - n0} criteria met.', '']
    wall = time.monotonic() - t0
    counts = '; '.join(f'{pr} {md}: {a} of {b}' for (pr, md), (a, b) in per_preset.items())
    names = ' and '.join({'remus100': 'the REMUS 100', 'table1': 'table1'}[pr]
                         for pr in presets)
    head = [f'# The issue-17 envelope on {names}', '',
            'Generated by `envelope_remus` (auv_plant_sim.studies.envelope_remus); regenerate '
            'with:', '', f'    nice -n 10 {command}' if command else '    (run())', '',
            'Vehicle configuration: config/autopilot.yaml + config/sim_lockstep.yaml'
            + (f' with {overrides}' if overrides else ' (the defaults)') + '. Cells: the value, '
            'then pass or **FAIL** against the target in the column head.', '',
            f'{n_runs} runs in {wall:.0f} s wall (1 process); seeds as `acceptance --envelope`'
            ' (from 101; table1 from 301).', '',
            f'**{met} of {total} criteria met** in this subset ({counts}).', '']
    return '\n'.join(head + lines), (met, total)


def main(argv=None):
    p = cli.ArgumentParser(prog='envelope_remus', description='A REMUS subset of the issue-17 '
                           'envelope table (the jobs of acceptance --envelope).')
    p.add_argument('--presets', nargs='+', choices=PRESETS, default=['remus100'],
                   help='the plants (default remus100)')
    p.add_argument('--speeds', nargs='+', type=float, default=list(ar.ENVELOPE_SPEEDS),
                   help='REMUS speeds, m/s')
    p.add_argument('--table1-scales', nargs='+', type=float, default=list(TABLE1_SCALES),
                   help='table1: forward-speed factors (model.scale.u) x 3 m/s')
    p.add_argument('--rates', nargs='+', type=float, default=list(ar.ENVELOPE_FIN_RATES))
    p.add_argument('--delays', nargs='+', type=float, default=list(ar.ENVELOPE_DELAYS))
    p.add_argument('--modes', nargs='+', choices=('pid', 'fuzzy'), default=['pid', 'fuzzy'])
    p.add_argument('--cases', nargs='+', default=['step', 'hold'],
                   help='step, hold, wave5, wave8, wave15')
    p.add_argument('--out', type=cli.output_file)
    ar.add_vehicle_arguments(p)
    args = p.parse_args(argv)
    try:
        over = ar.vehicle_overrides(args.params_file, args.params)
    except ConfigError as e:
        return cli.error('envelope_remus', e)
    text, _ = run(args.speeds, args.rates, args.delays, args.modes, args.cases, over,
                  command=_command(args), presets=tuple(args.presets),
                  table1_scales=tuple(args.table1_scales))
    print(text)
    if args.out:
        with open(args.out, 'w') as f:
            f.write(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

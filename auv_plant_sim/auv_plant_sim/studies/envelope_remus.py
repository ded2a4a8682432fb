"""envelope_remus: a subset of the issue-17 envelope table (``acceptance --envelope``) on the
REMUS 100, as markdown.

    python -m auv_plant_sim.studies.envelope_remus [--speeds 1.5 2.0 2.5] [--rates 0.5 0.2]
        [--delays 0 0.08] [--modes pid fuzzy] [--cases step hold] [--params-file FILE ...]
        [-p name:=value ...] [--out docs/acceptance_envelope_remus.md]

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

__all__ = ['run_case', 'run', 'main']


def run_case(job):
    """One envelope job: (the series the criteria need, the monitor's info)."""
    files, ov = job
    values = copy.deepcopy(ar._base_values(files))
    for node, params in ov.items():
        specs = {s.name: s for s in NODES[node]}
        for name, v in params.items():
            values[node][name] = check_value(specs[name], v)
    s, info = simulate(values)
    out = {k: s[k] for k in ('t', 'depth_true', 'depth_setpoint', 'delta_s', 'pitch_true')}
    if values['plant_sim']['disturbance.wave_amplitude'] > 0.0:
        out['uncontrolled_p2p'] = ar.uncontrolled_p2p(values['plant_sim'])
    mon = info['monitor']
    return out, mon


def _command(args):
    """The command line that regenerates this output (written into it)."""
    parts = ['python -m auv_plant_sim.studies.envelope_remus',
             '--speeds ' + ' '.join(f'{x:g}' for x in args.speeds),
             '--rates ' + ' '.join(f'{x:g}' for x in args.rates),
             '--delays ' + ' '.join(f'{x:g}' for x in args.delays),
             '--modes ' + ' '.join(args.modes), '--cases ' + ' '.join(args.cases)]
    parts += [f'--params-file {f}' for f in args.params_file]
    parts += [f'-p {x}' for x in args.params]
    if args.out:
        parts.append(f'--out {args.out}')
    return ' '.join(parts)


def run(speeds, rates, delays, modes, cases, overrides=None, progress=sys.stderr,
        command=None):
    """The markdown and the counts (met, criteria). ``command``: the command line written at
    the top (how to regenerate it)."""
    ar._VEHICLE_OVERRIDES.clear()
    ar._VEHICLE_OVERRIDES.update(overrides or {})
    t0 = time.monotonic()
    lines, met, total = [], 0, 0
    pitch_limit = ar._base_values(tuple(ar._files('vehicle pid', 'remus100')))[
        'depth_controller']['pitch_limit']
    lim = math.degrees(pitch_limit) + 2.0
    n_runs = 0
    for mode in modes:
        c = f'vehicle {mode}'
        jobs = {k: j for k, j in ar.envelope_jobs(c, ('remus100',), 101).items()
                if k[1] in speeds and k[4] in cases and
                (k[4].startswith('wave') or (k[2] in rates and k[3] in delays))}
        runs, mons = {}, {}
        for key, job in jobs.items():
            runs[key], mons[key] = run_case(job)
            n_runs += 1
            if progress is not None:
                print(f'envelope_remus: {c} {key} done ({time.monotonic() - t0:.0f} s)',
                      file=progress, flush=True)
        rows, waves = ar.envelope_rows(runs, pitch_limit)
        lines += [f'## {c}', '', '| U, m/s | fin rate, rad/s | delay, s | '
                  + ' | '.join(f'{n} (<= {ar.ENVELOPE_TARGETS[n]:g})' if n in
                               ar.ENVELOPE_TARGETS else f'{n} (<= {lim:.1f})'
                               for n in ar.ENVELOPE_COLUMNS)
                  + ' | monitor: step | monitor: hold |', '|---|---|---|'
                  + '---|' * len(ar.ENVELOPE_COLUMNS) + '---|---|']
        for (preset, u, rate, delay), r in rows.items():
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
                m = mons.get((preset, u, rate, delay, case))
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
            for (preset, u, period), (ratio, ok, ctrl, unc, pitch, pok) in waves.items():
                lines.append(f'| {u:g} | {period:g} | {ctrl:.4g} | {unc:.4g} | '
                             f'{ar._cell(ratio, ok)} | {ar._cell(pitch, pok)} |')
                total += 2
                met += bool(ok) + bool(pok)
        lines.append('')
    wall = time.monotonic() - t0
    head = ['# The issue-17 envelope on the REMUS 100', '',
            'Generated by `envelope_remus` (auv_plant_sim.studies.envelope_remus); regenerate '
            'with:', '', f'    nice -n 10 {command}' if command else '    (run())', '',
            'Vehicle configuration: config/autopilot.yaml + config/sim_lockstep.yaml'
            + (f' with {overrides}' if overrides else ' (the defaults)') + '. Cells: the value, '
            'then pass or **FAIL** against the target in the column head.', '',
            f'{n_runs} runs in {wall:.0f} s wall (1 process); seeds as `acceptance --envelope`'
            ' (from 101).', '', f'**{met} of {total} criteria met** in this subset.', '']
    return '\n'.join(head + lines), (met, total)


def main(argv=None):
    p = cli.ArgumentParser(prog='envelope_remus', description='A REMUS subset of the issue-17 '
                           'envelope table (the jobs of acceptance --envelope).')
    p.add_argument('--speeds', nargs='+', type=float, default=list(ar.ENVELOPE_SPEEDS))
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
                  command=_command(args))
    print(text)
    if args.out:
        with open(args.out, 'w') as f:
            f.write(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

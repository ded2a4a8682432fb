"""waves: the wave table of issue 17 (item 4) and the hold's fin activity, markdown.

    python -m auv_plant_sim.studies.waves [--mode pid] [--plants table1:3 remus100:1.5 ...]
        [--periods 5 6 8 10 12 15] [--hold] [-p NAME:=VALUE ...]

Every run is ``acceptance_report.run_job`` (a ``simulate`` run from config/autopilot.yaml +
config/sim_lockstep.yaml, the acceptance conditions: stern plane 0.4 rad / 0.5 rad/s / 0.1 s,
2 cm depth noise) holding 10 m for 180 s under a heave wave of 0.1 m/s amplitude. Each cell:
true-depth peak-to-peak over the last 60 s, controlled over uncontrolled (the same plant with
the stern plane held at 0: ``uncontrolled_p2p``), and in brackets the RMS commanded fin rate
over the same window (rad/s). ``--hold`` adds the calm hold (no wave): true-depth p2p and RMS
commanded fin rate. ``-p`` puts depth_controller parameters on the vehicle configuration.
Seeds: 777 + the period's index (waves), 102 (hold).
"""

import sys

from auv_depth_control import cli
from auv_depth_control.exceptions import ConfigError
from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies.acceptance import actuator_activity, peak_to_peak

__all__ = ['PERIODS', 'wave_row', 'hold_row', 'main']

PERIODS = (5.0, 6.0, 8.0, 10.0, 12.0, 15.0)
AMPLITUDE = 0.1


def _plant(preset, u):
    return ar._env_plant(preset, u)


def wave_row(mode, preset, u, periods=PERIODS, overrides=None):
    """[(ratio, RMS fin rate)] per period for the vehicle configuration in ``mode``."""
    ar._VEHICLE_OVERRIDES.clear()
    ar._VEHICLE_OVERRIDES.update(overrides or {})
    out = []
    for i, period in enumerate(periods):
        wave = dict(_plant(preset, u), **{'disturbance.wave_amplitude': AMPLITUDE,
                                          'disturbance.wave_period': float(period)})
        r = ar.run_job(ar._job(f'vehicle {mode}', preset,
                               ar._case(10.0, 10.0, 180.0, 777 + i), **wave))
        a = actuator_activity(r['t'], r['delta_s'], 0.4, window=60.0)
        out.append((peak_to_peak(r['t'], r['depth_true']) / r['uncontrolled_p2p'],
                    a['rms_rate']))
    return out


def hold_row(mode, preset, u, overrides=None, seed=102):
    """(true-depth p2p over the last 60 s, RMS commanded fin rate) of a calm 10 m hold."""
    ar._VEHICLE_OVERRIDES.clear()
    ar._VEHICLE_OVERRIDES.update(overrides or {})
    r = ar.run_job(ar._job(f'vehicle {mode}', preset, ar._case(10.0, 10.0, 180.0, seed),
                           **_plant(preset, u)))
    a = actuator_activity(r['t'], r['delta_s'], 0.4, window=60.0)
    return peak_to_peak(r['t'], r['depth_true']), a['rms_rate']


def _plant_arg(text):
    preset, _, u = text.partition(':')
    if preset not in ('table1', 'remus100') or not u:
        raise ValueError(f'expected table1:U or remus100:U, got {text!r}')
    return preset, float(u)


def main(argv=None):
    p = cli.ArgumentParser(prog='waves', description='Wave rejection and hold fin activity '
                           'of the vehicle configuration (issue 17), markdown.')
    p.add_argument('--mode', choices=('pid', 'fuzzy'), default='pid')
    p.add_argument('--plants', nargs='+', type=_plant_arg,
                   default=[('table1', 3.0), ('remus100', 1.0), ('remus100', 1.5),
                            ('remus100', 2.5)], metavar='PRESET:U')
    p.add_argument('--periods', nargs='+', type=cli.number(0.5, 100.0), default=list(PERIODS))
    p.add_argument('--hold', action='store_true', help='also the calm hold')
    cli.add_override_argument(p, 'a depth_controller parameter of the vehicle configuration')
    args = p.parse_args(argv)
    try:
        over = ar.vehicle_overrides((), args.params)
    except ConfigError as e:
        return cli.error('waves', e)
    print(f'mode {args.mode}, overrides {over or "none"}')
    print('')
    print('| plant | ' + ' | '.join(f'{t:g} s' for t in args.periods)
          + (' | hold p2p, m | hold RMS rate |' if args.hold else ' |'))
    print('|---|' + '---|' * (len(args.periods) + (2 if args.hold else 0)))
    for preset, u in args.plants:
        row = wave_row(args.mode, preset, u, args.periods, over)
        cells = [f'{r:.3f} ({rr:.3f})' for r, rr in row]
        if args.hold:
            hp, hr = hold_row(args.mode, preset, u, over)
            cells += [f'{hp:.4f}', f'{hr:.3f}']
        print(f'| {preset} {u:g} m/s | ' + ' | '.join(cells) + ' |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

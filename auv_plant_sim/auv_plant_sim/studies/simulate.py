"""simulate: the closed loop of the three nodes in one process, from their parameter files.

    simulate --params-file A.yaml [--params-file B.yaml ...] [-p [node:]name:=value ...]
             [--out run.csv] [--duration S]

The files are the ones the nodes take (``ros2 run ... --ros-args --params-file A.yaml``): the
``plant_sim`` block sets the plant, actuator, noise, disturbances, initial depth and
``sim.duration``; the ``setpoint`` block the profile; the ``depth_controller`` block the
controller. Values are checked as rclpy and the schemas check them (type, bounds, choices,
then the whole set); the first problem ends the program with one line naming the file or
option and the parameter, exit status 2.

What runs is what the simulation-time lockstep of the nodes runs (config/sim_lockstep.yaml),
step for step (test/test_simulate.py shows it equal to a lockstep run of the three nodes):

- the plant (``plant_for``: the linear ``DepthPlanePlant`` or the nonlinear ``RemusPlant``)
  with the period 1 / ``sim.publish_rate_hz`` split into the node's substeps (one in sim-time
  mode; ``sim.rate_hz / sim.publish_rate_hz`` in wall-clock mode), its state published at
  t_k = k / publish_rate, stamped to the nanosecond;
- the ``SetpointGenerator`` sampled at each stamp minus ``time_origin`` (``trigger: clock``),
  its depth rate passed on only when ``publish_depth_rate`` is true;
- the controller node's ``Autopilot`` (input checks, clamping, depth-envelope failsafe, the
  dual loop) stepped once per state with the measured speed; a rejected state gets no answer,
  as in the node, whose watchdog then sends the failsafe command after ``watchdog.timeout``
  (if that is shorter than the plant's ``sim.lockstep_timeout``; otherwise the plant steps
  with the last command held);
- the plant stepping with that command until t >= ``sim.duration`` (``--duration``
  overrides it); the last state (t = duration) is answered but not integrated.

Output: a CSV (``COLUMNS``, one row per stamp, full float precision) and the metrics as JSON
on stdout (``run_metrics``).
"""

from argparse import ArgumentTypeError
import csv
import json
import math
import sys

import numpy as np

from auv_depth_control import cli
from auv_depth_control.actuator_monitor import ActuatorSupervisor
from auv_depth_control.autopilot import Autopilot
from auv_depth_control.cli import Override, override, resolve_overrides
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import controller_from_params, monitor_from_params
from auv_depth_control.parameters.controller import NODE_PARAMS as CONTROLLER_NODE_PARAMS
from auv_depth_control.parameters.files import find_config
from auv_depth_control.parameters.schema import (
    check_params_file,
    check_value,
    load_yaml_params,
)
from auv_depth_control.parameters.setpoint import NODE_PARAMS as SETPOINT_NODE_PARAMS
from auv_depth_control.parameters.setpoint import setpoint_from_params
from auv_depth_control.setpoint import SetpointGenerator
from auv_plant_sim.fin_encoder import encoder_from_params, FinEncoder
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.remus import plant_for
from auv_plant_sim.studies.acceptance import (
    actuator_activity,
    overshoot_pct,
    peak_to_peak,
    settling_time,
)

__all__ = ['NODES', 'COLUMNS', 'load_parameters', 'simulate', 'run_metrics', 'write_csv',
           'MAX_STATES', 'main']

NODES = {'plant_sim': PLANT_PARAMS, 'setpoint': SETPOINT_NODE_PARAMS,
         'depth_controller': CONTROLLER_NODE_PARAMS}

# One row per state stamp. depth_setpoint(_rate): as the setpoint node publishes them; depth,
# depth_rate, pitch, pitch_rate, speed_measured: the state message; *_true: the plant's state;
# delta_s: the command; delta_s_actual: the stern plane at t_k; the rest: ControllerState.
COLUMNS = ('t', 'depth_setpoint', 'depth_setpoint_rate', 'depth', 'depth_true', 'depth_rate',
           'pitch', 'pitch_true', 'pitch_rate', 'speed_measured', 'delta_s', 'delta_s_actual',
           'pitch_reference', 'feedforward_pitch', 'fuzzy_output', 'lead_output',
           'reference_depth', 'reference_rate', 'depth_estimate', 'depth_rate_estimate',
           'heave_estimate', 'speed', 'status', 'state_rejected')

def _parse_override(text):
    """'[node:]name:=value' (as ``--ros-args -p`` takes it) -> ``cli.Override``."""
    if isinstance(text, Override):
        return text
    try:
        return override(text)
    except ArgumentTypeError as e:
        raise ConfigError(f'-p {text}: {e}') from None


def load_parameters(files, overrides=()):
    """{node: {name: value}} for the three nodes from the parameter files (in order, as rclpy
    overlays them) and ``node:name:=value`` overrides; ConfigError naming the file or the
    option and the parameter."""
    for path in files:   # each file checked as the node checks it at start
        for node, specs in NODES.items():
            check_params_file(path, node, specs)
    values = {node: load_yaml_params(files, node, specs) for node, specs in NODES.items()}
    over = resolve_overrides([_parse_override(t) for t in overrides], NODES)
    for node, items in over.items():
        values[node].update(items)
    for node, specs in NODES.items():
        for s in specs:
            values[node][s.name] = check_value(s, values[node][s.name])
    return values


def _stamp(t):
    """t (s) as the ROS stamp the node publishes (integer ns) and as read back (s)."""
    ns = int(round(t * 1e9))
    return ns, ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9


def _build(values):
    built = {}
    for node, build in (('plant_sim', plant_from_params), ('setpoint', setpoint_from_params),
                        ('depth_controller', controller_from_params)):
        try:
            built[node] = build(dict(values[node]))
        except ConfigError as e:
            raise ConfigError(f'{node}: {e}') from None
    return built


def simulate(values, duration=None, injector=None):
    """Run the closed loop from ``load_parameters`` values; returns ({column: array}, info).

    ``injector`` (an ``identification.ExcitationInjector``, or anything with its
    ``on_state(t, depth, pitch)`` and ``command(t, nominal)``) sits between the controller and
    the plant as the ``ident_manoeuvre`` node does: column delta_s is then what the plant got."""
    built = _build(values)
    p, sp, cp = values['plant_sim'], values['setpoint'], values['depth_controller']
    model, actuator, disturbance, noise, x0 = built['plant_sim']
    cfg, settings = built['depth_controller']
    duration = p['sim.duration'] if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError('plant_sim: sim.duration: 0 runs for ever: give --duration')
    publish = p['sim.publish_rate_hz']
    period = 1.0 / publish
    rate = publish if p['sim.clock_mode'] == 'sim' else p['sim.rate_hz']
    substeps = max(1, int(round(rate / publish)))
    plant = plant_for(model, period / substeps, actuator, disturbance, noise, x0)
    generator = SetpointGenerator(built['setpoint'])
    t_origin = sp['time_origin'] if sp['time_origin'] >= 0.0 else None
    with_rate = bool(sp['publish_depth_rate'])
    autopilot = Autopilot(cfg, settings, 1.0 / cp['rate_hz'])
    # The actuator monitor as the node runs it, with the fin feedback the plant would publish.
    supervisor = ActuatorSupervisor(monitor_from_params(cp), autopilot)
    enc = encoder_from_params(p)
    encoder = FinEncoder(enc) if enc.enabled else None
    fin_rows = []
    # Wall clock of the controller's watchdog: zero time per answered step; a rejected state
    # costs the wait until the watchdog (or the plant's lockstep timeout) acts.
    wall = 0.0
    watchdog_first = settings.watchdog_timeout < p['sim.lockstep_timeout']
    command = 0.0   # what the plant holds
    rows = []
    while True:
        m = plant.measure()
        t = plant.t
        _, stamp = _stamp(t)
        if t_origin is None:
            t_origin = stamp
        z_sp, z_sp_rate, _ = generator.sample(stamp - t_origin)
        z_sp_rate = z_sp_rate if with_rate else 0.0
        autopilot.on_setpoint(float(z_sp), z_sp_rate if with_rate else None, wall)
        reason = autopilot.on_state(stamp, float(m.depth), float(m.depth_rate), float(m.pitch),
                                    float(m.pitch_rate), wall, None, float(m.speed))
        fin = None if encoder is None else encoder.read(t, plant.delta_s).position
        if reason and watchdog_first:
            wall += settings.watchdog_timeout + 1e-3
        if not reason or watchdog_first:
            r = autopilot.step(wall, delta_bounds=supervisor.bounds(fin))
            command, status, out = r.delta_s, r.status, r.loop
            mon = supervisor.after_step(stamp, r, fin)
            fin_rows.append((t, math.nan if fin is None else fin, mon.level,
                             autopilot.ctrl.config.delta_rate_limit))
        else:
            wall += 4.0 * p['sim.lockstep_timeout']
            status, out = -1, autopilot.ctrl.last
        applied = command
        if injector is not None:
            injector.on_state(t, float(m.depth), float(m.pitch))
            applied = injector.command(t, command)
        rows.append((t, z_sp, z_sp_rate, m.depth, plant.state[1], m.depth_rate, m.pitch,
                     plant.state[2], m.pitch_rate, m.speed, applied, plant.delta_s,
                     out.pitch_reference, out.feedforward_pitch, out.fuzzy_output,
                     out.lead_output, out.reference_depth, out.reference_rate,
                     out.depth_estimate, out.depth_rate_estimate, out.heave_estimate, out.speed,
                     status, float(bool(reason))))
        if t >= duration - 1e-9:
            break
        for _ in range(substeps):
            plant.step(applied)
    arr = np.array(rows, dtype=float)
    series = {c: arr[:, i].copy() for i, c in enumerate(COLUMNS)}
    info = {'model': model.name, 'mode': cfg.mode, 'duration': duration,
            'control_rate_hz': cp['rate_hz'], 'state_rate_hz': publish, 'substeps': substeps,
            'rejected_state': autopilot.rejected_state, 'clamped_setpoint':
            autopilot.clamped_setpoint, 'stale_events': autopilot.stale_events,
            'delta_limit': cfg.delta_limit, 'initial_depth': x0[1],
            'setpoint': built['setpoint'], 'disturbance': disturbance,
            'monitor': {'detections': supervisor.detections,
                        'reconfigurations': supervisor.reconfigurations,
                        'level': supervisor.status.level, 'reason': supervisor.status.reason,
                        'derating': supervisor.applied.describe()}}
    fa = np.array(fin_rows, dtype=float).reshape(-1, 4)
    info['monitor_series'] = {k: fa[:, i].copy() for i, k in enumerate(
        ('t', 'fin_measured', 'monitor_level', 'delta_rate_limit'))}
    return series, info


def identified_step(a, b, depth_row, speed, drag, controller, actuator, noise=0.0,
                    duration=120.0, step=10.0, seed=7, with_fin=False, disturbance=None):
    """A ``step`` m depth step from 5 m on an identified model, the closed loop of the nodes
    (``simulate``: the plant, the setpoint, the controller's Autopilot and actuator monitor)
    with the controller parameters ``controller`` ({name: value} over the shipped file) and
    the stated ``actuator`` {limit, rate_limit, time_constant, delay}. ``a``/``b``/
    ``depth_row``: the fit's linear part (states [q, theta] with a pitch fit, [w, q, theta]
    and the cross-flow ``drag`` (Z_ww, Z_qq, M_ww, M_qq) with a heave-pitch fit; identify's
    plant files). Returns (t, true depth, true pitch), and the commanded stern plane with
    ``with_fin`` (``step`` 0: a hold, for the noise response). ``disturbance``: plant
    parameters {``disturbance.*``: value} (tune's heave case). Registered as ``identified_step`` in
    the ``auv_depth_control.vehicle_models`` entry points for ``tune`` (which runs no
    simulator of its own)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    values = load_parameters([find_config('autopilot.yaml'), find_config('plant_sim.yaml'),
                              find_config('sim_lockstep.yaml')])
    plant = values['plant_sim']
    if len(b) == 3:
        plant.update({'model.source': 'heave_pitch', 'model.heave_pitch.speed': float(speed),
                      'model.heave_pitch.A': [float(v) for v in a.reshape(-1)],
                      'model.heave_pitch.B': [float(v) for v in b],
                      'model.heave_pitch.drag': [float(v) for v in drag],
                      'model.heave_pitch.depth_row': [float(depth_row[0]),
                                                      float(depth_row[2])]})
    else:   # [q, theta]: the structured [q, z, theta] matrices
        plant.update({'model.source': 'matrices',
                      'model.A': [float(a[0, 0]), 0.0, float(a[0, 1]), 0.0, 0.0,
                                  float(depth_row[1]), 1.0, 0.0, 0.0],
                      'model.B': [float(b[0]), 0.0, 0.0]})
    plant.update({'actuator.' + k: float(v) for k, v in actuator.items()})
    plant.update({'noise.depth_std': float(noise), 'noise.seed': int(seed),
                  'initial.depth': 5.0})
    for k, v in (disturbance or {}).items():
        if not k.startswith('disturbance.'):
            raise ConfigError(f'identified_step: disturbance: {k} is not a disturbance.* '
                              'parameter')
        plant[k] = float(v)
    values['setpoint'].update({'initial_depth': 5.0, 'step_times': [0.0, 10.0],
                               'step_depths': [5.0, 5.0 + step]})
    values['depth_controller'].update(controller)
    for node, specs in NODES.items():
        for spec in specs:
            values[node][spec.name] = check_value(spec, values[node][spec.name])
    series, _ = simulate(values, duration=duration)
    if with_fin:
        return series['t'], series['depth_true'], series['pitch_true'], series['delta_s']
    return series['t'], series['depth_true'], series['pitch_true']


def run_metrics(series, info, window=60.0):
    """Metrics of one run (JSON-ready): actuator activity (first command's jump included),
    error integrals, the last-window peak-to-peak of true depth and delta_s (limit cycles),
    and, as the profile calls for, step (settling that holds to the end), sinusoid and heave
    numbers. NaN (not settled, no data) becomes null."""
    t, z, zsp = series['t'], series['depth_true'], series['depth_setpoint']
    e = zsp - z
    act = actuator_activity(t, series['delta_s'], info['delta_limit'])
    d_rate = np.diff(np.concatenate([[0.0], series['delta_s']]))
    m = {'model': info['model'], 'mode': info['mode'], 'duration': info['duration'],
         'samples': len(t), 'max_abs_delta_s': act['max_abs'],
         'max_abs_delta_s_rate': act['max_rate'], 'rms_delta_s_rate': act['rms_rate'],
         'delta_s_total_variation_per_s': float(np.sum(np.abs(d_rate)) / max(t[-1] - t[0],
                                                                              1e-9)),
         'saturated_fraction': act['saturated'],
         'iae': float(np.trapezoid(np.abs(e), t)), 'rms_error': float(np.sqrt(np.mean(e ** 2))),
         'depth_peak_to_peak_last': peak_to_peak(t, z, window),
         'delta_s_peak_to_peak_last': peak_to_peak(t, series['delta_s'], window),
         'window': window, 'rejected_state': info['rejected_state'],
         'clamped_setpoint': info['clamped_setpoint'], 'stale_events': info['stale_events']}
    if 'monitor' in info:
        mon = info['monitor']
        m['monitor_level'] = mon['level']
        m['monitor_reason'] = mon['reason']
        m['monitor_derating'] = mon['derating']
        m['monitor_reconfigurations'] = mon['reconfigurations']
        m['monitor_detections'] = [[round(t, 3), k, lv, r] for t, k, lv, r in mon['detections']]
    sp, d = info['setpoint'], info['disturbance']
    z0 = info['initial_depth']
    if sp.profile == 'sinusoid':
        k = t >= t[0] + sp.sine_period
        m['sinusoid_rms_error'] = float(np.sqrt(np.mean(e[k] ** 2))) if k.any() else None
    else:
        zf = sp.step_depths[-1] if sp.step_depths else sp.initial_depth
        if abs(zf - z0) > 1e-9:
            k = t >= sp.step_times[-1] if len(sp.step_depths) > 1 else np.ones(len(t), bool)
            m['overshoot_pct'] = overshoot_pct(t[k], z[k], z0, zf)
            m['settling_time_2pct'] = settling_time(t, z, z0, zf, 0.02 * abs(zf - z0))
        m['final_error'] = float(zf - z[-1])
    if d.heave_rate != 0.0:
        after = t >= d.heave_rate_start
        late = t >= d.heave_rate_start + window
        m['heave_peak_deviation'] = float(np.max(np.abs(e[after]))) if after.any() else None
        m['heave_mean_offset_late'] = float(np.mean(-e[late])) if late.any() else None
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in m.items()}


def write_csv(path, series):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for row in zip(*(series[c] for c in COLUMNS)):
            w.writerow([repr(float(v)) for v in row])


# The longest run simulate takes: its rows are kept in memory (about 1.3 kB each).
MAX_STATES = 360_000   # 2 h of simulation at 50 Hz


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    p = cli.ArgumentParser(
        prog='simulate', description='Closed loop of plant_sim, setpoint and depth_controller '
        'in one process, from the parameter files of the nodes (what their lockstep run does).')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   type=cli.input_file,
                   help='ROS parameter file, as the nodes take it (repeat: later ones win)')
    cli.add_override_argument(p, 'NODE is plant_sim, setpoint or depth_controller (may be '
                              'left out when only one of them has NAME)')
    p.add_argument('--out', type=cli.output_file,
                   help='CSV of the run (one row per state stamp)')
    p.add_argument('--duration', type=cli.positive(unit='s'),
                   help=f's; overrides plant_sim sim.duration (at most {MAX_STATES} states: '
                   f'{MAX_STATES / 50 / 3600:g} h at 50 Hz)')
    args = p.parse_args(argv)
    try:
        values = load_parameters(args.params_file, args.params)
        plant = values['plant_sim']
        duration = plant['sim.duration'] if args.duration is None else args.duration
        states = duration * plant['sim.publish_rate_hz']
        if 0.0 < states < 1.0:
            where = '--duration' if args.duration is not None else 'plant_sim: sim.duration'
            raise ConfigError(f'{where}: {duration:g} s is shorter than one state period '
                              f'({1.0 / plant["sim.publish_rate_hz"]:g} s)')
        if states > MAX_STATES:
            where = '--duration' if args.duration is not None else 'plant_sim: sim.duration'
            raise ConfigError(f'{where}: {duration:g} s is {states:.3g} states at '
                              f'{plant["sim.publish_rate_hz"]:g} Hz: at most {MAX_STATES}')
        series, info = simulate(values, args.duration)
    except ConfigError as e:
        return cli.error('simulate', f'bad parameter: {e}')
    if args.out:
        write_csv(args.out, series)
    print(json.dumps(run_metrics(series, info), indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())

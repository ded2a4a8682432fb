"""identify: fit the depth plane at each speed from recorded runs (bags or ``simulate`` CSVs).

    identify RUN [RUN ...] --out DIR [--lag 0.1 --rate-limit 0.5 --limit 0.4]
             [--structure auto|pitch|heave_pitch] [--skip 20] [--fit-fraction 0.7]

A RUN is a rosbag2 directory (topics ``state`` and ``delta_s_cmd``, and ``joint_states`` when
the fin reports its angle; namespaced topics are found too) or a ``simulate --out`` CSV. Each
run is one speed point (its median measured speed; a run whose speed wanders by more than 5 %
is refused). The stern-plane angle is the measured one where the data has it (JointState
``stern_plane``, the CSV's delta_s_actual), otherwise the command through the actuator stated
with --lag/--rate-limit/--limit. Writes DIR/family.yaml (the models, coefficients with 95 %
intervals, VAF on held-out data, residual noise, warnings: the input of ``tune``), one plant
parameter file per speed (DIR/plant_<U>.yaml, ``model.source: matrices``: what ``plant_sim``
and ``simulate`` take) and DIR/identification.md (the table).
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np
import yaml

from auv_depth_control.exceptions import BagError, ConfigError
from auv_depth_control.identification import actuator_response, fit_segment, Segment

__all__ = ['load_run', 'write_family', 'main']

_JOINT = 'stern_plane'


def _from_csv(path):
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        raise ConfigError(f'{path}: no data rows')
    head = rows[0]
    need = ('t', 'depth', 'depth_rate', 'pitch', 'pitch_rate', 'delta_s')
    missing = [c for c in need if c not in head]
    if missing:
        raise ConfigError(f'{path}: not a simulate CSV (missing columns {missing})')
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], float)
    except ValueError as e:
        raise ConfigError(f'{path}: {e}') from None
    col = {c: data[:, i] for i, c in enumerate(head)}
    speed = col.get('speed_measured', col.get('speed'))
    if speed is None:
        raise ConfigError(f'{path}: no speed column')
    fin = col.get('delta_s_actual')
    return (col['t'], col['depth'], col['depth_rate'], col['pitch'], col['pitch_rate'], speed,
            col['delta_s'], fin)


def _topic_role(topic, msgtype):
    base = topic.rsplit('/', 1)[-1]
    if msgtype.endswith('DepthPlaneState') and base == 'state':
        return 'state'
    if msgtype.endswith('SternPlaneCommand') and base == 'delta_s_cmd':
        return 'command'
    if msgtype == 'sensor_msgs/msg/JointState':
        return 'fin'
    return None


def _from_bag(path):
    from auv_depth_control.bag.definitions import typestore_from_connections
    from auv_depth_control.bag.storage import open_reader
    st, cmd, fin = [], [], []
    with open_reader(path) as reader:
        conns = [c for c in reader.connections if _topic_role(c.topic, c.msgtype)]
        roles = {c.id: _topic_role(c.topic, c.msgtype) for c in conns}
        if 'state' not in roles.values() or 'command' not in roles.values():
            raise ConfigError(f'{path}: needs the topics state (DepthPlaneState) and '
                              f'delta_s_cmd (SternPlaneCommand); it has '
                              f'{sorted({c.topic for c in reader.connections})}')
        store = typestore_from_connections(conns)
        for conn, _, data in reader.messages(conns):
            try:
                m = store.deserialize_cdr(data, conn.msgtype)
            except Exception:   # noqa: BLE001 - a corrupt message is skipped, and counted
                continue
            ts = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            role = roles[conn.id]
            if role == 'state':
                st.append((ts, m.depth, m.depth_rate, m.pitch, m.pitch_rate,
                           m.speed if m.has_speed else math.nan))
            elif role == 'command':
                cmd.append((ts, m.delta_s))
            elif _JOINT in list(m.name):
                i = list(m.name).index(_JOINT)
                if i < len(m.position):
                    fin.append((ts, m.position[i]))
    if len(st) < 200:
        raise ConfigError(f'{path}: {len(st)} states: too short to identify')
    st = np.array(sorted(set(st)), float)
    if np.all(np.isnan(st[:, 5])):
        raise ConfigError(f'{path}: the states carry no speed (has_speed false): give '
                          '--speed')
    t = st[:, 0]
    cmd = np.array(sorted(cmd), float)
    # The command in force at each state: the last one stamped at or before it (lockstep:
    # the command answering that state, applied over the next step).
    idx = np.searchsorted(cmd[:, 0], t, side='right') - 1
    ok = idx >= 0
    command = np.where(ok, cmd[np.maximum(idx, 0), 1], cmd[0, 1])
    measured = None
    if len(fin) > len(st) // 2:
        fin = np.array(sorted(fin), float)
        measured = np.interp(t, fin[:, 0], fin[:, 1])
    return t, st[:, 1], st[:, 2], st[:, 3], st[:, 4], st[:, 5], command, measured


def load_run(path, actuator=(0.1, 0.5, 0.4), skip=20.0, speed=None):
    """One run as a ``Segment`` (its first ``skip`` s, the hold before the excitation, left
    out). ``actuator`` (lag s, rate limit rad/s, limit rad) turns commands into fin angles
    where the run has no measured angle."""
    if not os.path.exists(path):
        raise ConfigError(f'{path}: no such file or bag')
    try:
        if os.path.isfile(path) and path.endswith('.csv'):
            t, z, zr, th, q, u, cmd, fin = _from_csv(path)
        else:
            t, z, zr, th, q, u, cmd, fin = _from_bag(path)
    except BagError as e:
        raise ConfigError(str(e)) from None
    lag, rate, limit = actuator
    how = 'measured fin angle'
    held = False
    if fin is None and lag == 0.0 and rate == 0.0:
        fin, held = (np.clip(cmd, -limit, limit) if limit > 0 else cmd), True
        how = 'command (ideal actuator)'
    elif fin is None:
        fin = actuator_response(t, cmd, lag, rate, limit)
        how = f'command through a {lag:g} s lag, {rate:g} rad/s, {limit:g} rad actuator'
    k = t >= t[0] + skip
    if speed is None:
        uu = u[k][np.isfinite(u[k])]
        if len(uu) == 0:
            raise ConfigError(f'{path}: no speed samples: give --speed')
        speed = float(np.median(uu))
        spread = float(np.max(np.abs(uu - speed))) / speed if speed > 0 else math.inf
        if spread > 0.05:
            raise ConfigError(f'{path}: the speed varies by {100 * spread:.0f} % (one speed '
                              'point per run: cut it, or record one run per speed)')
    seg = Segment(t[k], z[k], zr[k], th[k], q[k], fin[k], speed, source=path, held=held)
    return seg, how


def _linear_part(r):
    """The fitted small-signal state space (what ``tune`` designs on): states, A, B (stern
    plane) and the depth-rate row z_dot = depth_row . x."""
    if r.structure == 'heave_pitch':
        states, row = ['w', 'q', 'theta'], [r.z_fit['a_zw'], 0.0, r.z_fit['a_z']]
    else:
        states, row = ['q', 'theta'], [0.0, r.z_fit['a_z']]
    return {'states': states, 'A': [[float(v) for v in a] for a in r.a],
            'B': [float(v) for v in r.b[:, 0]], 'depth_row': [float(v) for v in row]}


def _plant_params(r):
    """The plant_sim parameters of a fit: a heave-pitch fit as itself (``model.source:
    heave_pitch``, the linear part with the cross-flow drag: the heave of a vehicle with a Munk
    moment cannot be residualized into the 3-state form without losing its instability), a
    pitch fit as the structured [q, z, theta] matrices."""
    if r.structure != 'heave_pitch':
        return _model_params(r.model)
    co = {c.name: c.value for c in r.coefficients}
    return {'model.source': 'heave_pitch', 'model.heave_pitch.speed': float(r.speed),
            'model.heave_pitch.A': [float(v) for v in np.asarray(r.a).reshape(-1)],
            'model.heave_pitch.B': [float(v) for v in np.asarray(r.b)[:, 0]],
            'model.heave_pitch.drag': [float(co[k]) for k in ('Z_ww', 'Z_qq', 'M_ww', 'M_qq')],
            'model.heave_pitch.depth_row': [float(r.z_fit['a_zw']), float(r.z_fit['a_z'])]}


def _model_params(model):
    a, b = model.matrices()
    return {'model.source': 'matrices',
            'model.A': [float(v) for v in a.reshape(-1)],
            'model.B': [float(v) for v in b[:, 0]]}


def write_family(out, results):
    """DIR/family.yaml, DIR/plant_<U>.yaml per speed, DIR/identification.md."""
    os.makedirs(out, exist_ok=True)
    fam = []
    md = ['# Identified depth-plane models', '',
          'Coefficients with 95 % intervals (output-error fit; `~` = the data cannot tell '
          'it within 10 %), the variance accounted for on the held-out part of each run, '
          'the structured model [q, z, theta] the plant and `tune` take.', '']
    for (path, how), r in results:
        pitch_names = ('M_q', 'M_theta', 'M_delta_s')
        rel = max(r.coefficient(n).relative_ci for n in pitch_names)
        a_q, a_t, b_d, a_z = r.model.coefficients
        entry = {'speed': float(r.speed), 'source': path, 'fin_angle': how,
                 'structure': r.structure,
                 'model': {'a_q': a_q, 'a_theta': a_t, 'b_delta': b_d, 'a_z': a_z,
                           'inertia': r.model.inertia},
                 'coefficients': {c.name: [c.value, c.ci95, c.identifiable]
                                  for c in r.coefficients},
                 'linear': _linear_part(r),
                 'depth_kinematics': r.z_fit, 'vaf_held_out': r.vaf, 'vaf_fit': r.vaf_fit,
                 'noise': r.noise, 'relative_ci': float(rel),
                 'warnings': list(r.warnings)}
        fam.append(entry)
        name = f'plant_{r.speed:.2f}.yaml'
        with open(os.path.join(out, name), 'w') as f:
            f.write(f'# The depth plane identified at {r.speed:.3f} m/s from {path}\n')
            yaml.safe_dump({'plant_sim': {'ros__parameters': _plant_params(r)}}, f,
                           sort_keys=False)
        md.append(f'## {r.speed:.3f} m/s ({r.structure}; {os.path.basename(path)}; {how})')
        md.append('')
        md.append('| coefficient | value | 95 % | |')
        md.append('|---|---|---|---|')
        for c in r.coefficients:
            md.append(f'| {c.name} | {c.value:.5g} | +-{c.ci95:.2g} | '
                      f'{"" if c.identifiable else "~"} |')
        md.append(f'| a_z (z_dot per theta) | {r.z_fit["a_z"]:.5g} | '
                  f'+-{r.z_fit["a_z_ci95"]:.2g} | |')
        md.append('')
        md.append('VAF held out: ' + ', '.join(f'{k} {v:.1f} %' for k, v in r.vaf.items()))
        md.append(f'; structured model a_q {a_q:.4g}, a_theta {a_t:.4g}, b_delta {b_d:.4g}, '
                  f'a_z {a_z:.4g}; plant file `{name}`')
        for w in r.warnings:
            md.append(f'- WARNING: {w}')
        md.append('')
    fam.sort(key=lambda e: e['speed'])
    with open(os.path.join(out, 'family.yaml'), 'w') as f:
        f.write('# Depth-plane family identified by `identify`; the input of `tune`.\n')
        yaml.safe_dump({'family': fam}, f, sort_keys=False)
    with open(os.path.join(out, 'identification.md'), 'w') as f:
        f.write('\n'.join(md) + '\n')
    return fam


def _finite_pos(text):
    v = float(text)
    if not (math.isfinite(v) and v >= 0.0):
        raise argparse.ArgumentTypeError(f'must be finite and >= 0, got {text}')
    return v


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog='identify', description=__doc__.split('\n\n')[0])
    p.add_argument('runs', nargs='+', help='bag directories or simulate CSVs, one per speed')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--structure', default='auto', choices=('auto', 'pitch', 'heave_pitch'))
    p.add_argument('--lag', type=_finite_pos, default=0.1,
                   help='actuator lag, s (runs without a measured fin angle)')
    p.add_argument('--rate-limit', type=_finite_pos, default=0.5, help='rad/s (0 = none)')
    p.add_argument('--limit', type=_finite_pos, default=0.4, help='rad (0 = none)')
    p.add_argument('--skip', type=_finite_pos, default=20.0,
                   help='s left out at the start of each run (the hold)')
    p.add_argument('--fit-fraction', type=float, default=0.7,
                   help='the part of each run fitted; the rest checks the fit')
    p.add_argument('--inertia', type=float, default=8.33,
                   help='Iyy - M_qdot, kg m^2 (only scales pitch-moment disturbances)')
    args = p.parse_args(argv)
    out_parent = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_parent):
        print(f'identify: --out: the directory {out_parent} does not exist', file=sys.stderr)
        return 2
    results = []
    t0 = time.monotonic()
    for i, path in enumerate(args.runs):
        try:
            seg, how = load_run(path, (args.lag, args.rate_limit, args.limit), args.skip)
            print(f'identify: [{i + 1}/{len(args.runs)}] {path}: {len(seg.t)} samples at '
                  f'{seg.speed:.3f} m/s, fitting ...', file=sys.stderr, flush=True)
            r = fit_segment(seg, args.structure, args.fit_fraction, args.inertia)
        except ConfigError as e:
            print(f'identify: {e}', file=sys.stderr)
            return 2
        print(f'identify: [{i + 1}/{len(args.runs)}] {r.structure} model, held-out pitch VAF '
              f'{r.vaf["pitch"]:.1f} % ({time.monotonic() - t0:.1f} s)', file=sys.stderr,
              flush=True)
        for w in r.warnings:
            print(f'identify: WARNING at {seg.speed:.3f} m/s: {w}', file=sys.stderr)
        results.append(((path, how), r))
    speeds = [r.speed for _, r in results]
    if len({round(s, 3) for s in speeds}) != len(speeds):
        print(f'identify: two runs at the same speed ({speeds}): give one run per speed',
              file=sys.stderr)
        return 2
    write_family(args.out, results)
    with open(os.path.join(args.out, 'identification.md')) as f:
        print(f.read())
    print(f'identify: wrote {args.out}/family.yaml, identification.md and '
          f'{len(results)} plant files', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())

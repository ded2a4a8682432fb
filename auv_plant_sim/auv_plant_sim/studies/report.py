"""report: read recorded runs (rosbag2 folders) and write the metrics table and the figures.

Bags are named ``<preset>__<mode>__<scenario>`` (as the paper experiment writes them); the
scenario gives the reference and the metrics that apply. Messages are decoded with the message
definitions stored in each bag, so auv_interfaces need not be installed to make a report.

    report BAG [BAG ...] --out DIR [--robustness]

Writes DIR/report.md, DIR/metrics.csv, DIR/metrics.json and DIR/fig*.png.
"""

import copy
import csv
import functools
import json
import math
import os
import sys

import numpy as np

from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, scenario_metrics

__all__ = ['bag_row', 'read_run', 'run_metrics', 'write_metrics', 'write_report', 'claims_section',
           'study_parts', 'core_rows', 'robustness_rows', 'main', 'COLUMNS', 'SERIES_TOPICS']

COLUMNS = [('rise_time', 'rise [s]'), ('settling_time', 'settle 2% [s]'),
           ('overshoot_pct', 'overshoot [%]'), ('steady_state_error', 'ss error [m]'),
           ('iae', 'IAE [m s]'), ('itae', 'ITAE [m s^2]'),
           ('max_abs_delta_s', 'max abs delta_s [rad]'),
           ('max_abs_delta_s_rate', 'max abs delta_s rate [rad/s]'),
           ('rms_error', 'RMS err [m]'), ('phase_lag_s', 'lag [s]'),
           ('amplitude_ratio', 'amp. ratio'), ('disturbance_peak', 'dist. peak [m]'),
           ('recovery_time', 'recovery [s]')]


def parse_name(path):
    name = os.path.basename(os.path.normpath(path))
    parts = name.split('__')
    if len(parts) != 3 or parts[2] not in PAPER_SCENARIOS:
        raise ValueError(f'{path}: expected a bag named <preset>__<mode>__<scenario>')
    return parts


# The topics a run's series come from (controller_state and the others are not decoded).
SERIES_TOPICS = ('state', 'depth_setpoint', 'delta_s_cmd')


def read_run(path):
    """Series of one bag: dict of numpy arrays on the state stamps (s of sim time). Only the
    messages of ``SERIES_TOPICS`` are decoded."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    topics = {}
    with AnyReader([Path(path)]) as reader:
        conns = [c for c in reader.connections
                 if c.topic.rsplit('/', 1)[-1] in SERIES_TOPICS]
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            name = conn.topic.rsplit('/', 1)[-1]
            msg = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            # First message per stamp: in lockstep that is the answer the plant stepped with
            # (a watchdog command after the plant has ended carries the same stamp).
            topics.setdefault(name, {}).setdefault(round(t, 6), msg)
    state, sp, cmd = topics.get('state', {}), topics.get('depth_setpoint', {}), \
        topics.get('delta_s_cmd', {})
    ts = sorted(set(state) & set(cmd))
    if not ts:
        raise ValueError(f'{path}: no state/command pairs')
    sp_t = sorted(sp)
    sp_v = [sp[k].depth for k in sp_t]
    sp_r = [sp[k].depth_rate for k in sp_t]
    t = np.array(ts)
    return {
        't': t,
        'depth': np.array([state[k].depth for k in ts]),
        'depth_rate': np.array([state[k].depth_rate for k in ts]),
        'pitch': np.array([state[k].pitch for k in ts]),
        'delta_s': np.array([cmd[k].delta_s for k in ts]),
        'depth_setpoint': np.interp(t, sp_t, sp_v) if sp_t else np.full(len(t), math.nan),
        'depth_setpoint_rate': np.interp(t, sp_t, sp_r) if sp_t else np.zeros(len(t)),
    }


def run_metrics(scenario_name, s):
    sc = PAPER_SCENARIOS[scenario_name]
    d = sc.disturbance
    s = dict(s)
    # The output disturbance is added to the measurement only: the true depth is known.
    s['depth_true'] = s['depth'] - d.output_depth * (s['t'] >= d.output_depth_start)
    return scenario_metrics(sc, s)


def _fmt(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return '-'
    return f'{v:.3g}' if abs(v) < 1000 else f'{v:.0f}'


def metrics_table(rows):
    """Markdown table of metric rows: dicts with preset, mode, scenario and metric keys."""
    head = '| preset | mode | scenario | ' + ' | '.join(c[1] for c in COLUMNS) + ' |'
    sep = '|' + '---|' * (3 + len(COLUMNS))
    lines = [head, sep]
    for r in rows:
        lines.append(f'| {r["preset"]} | {r["mode"]} | {r["scenario"]} | '
                     + ' | '.join(_fmt(r.get(k)) for k, _ in COLUMNS) + ' |')
    return '\n'.join(lines)


def _panel(ax, s, title, ref=True, what='depth'):
    ax.set_title(title, fontsize=9)
    if what == 'depth':
        if ref:
            ax.plot(s['t'], s['depth_setpoint'], 'k--', lw=1, label='reference')
        ax.plot(s['t'], s['depth'], 'b', lw=1.2, label='depth')
        ax.set_ylabel('depth [m] (down)')
        ax.invert_yaxis()
    elif what == 'depth_rate':
        ax.plot(s['t'], s['depth_setpoint_rate'], 'k--', lw=1, label='reference rate')
        ax.plot(s['t'], s['depth_rate'], 'b', lw=1.2, label='depth rate')
        ax.set_ylabel('depth rate [m/s]')
    elif what == 'pitch':
        ax.plot(s['t'], s['pitch'], 'b', lw=1.2, label='pitch')
        ax.set_ylabel('pitch [rad] (nose up)')
    ax.set_xlabel('time [s]')
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(s['t'], s['delta_s'], 'r', lw=0.8, alpha=0.7, label='delta_s')
    ax2.set_ylabel('delta_s [rad]', color='r')
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc='best')


def figures(runs, out, preset):
    """Figure 8 (PID) and Figure 9 (fuzzy) like the paper's, plus a sinusoid comparison."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    def get(mode, sc):
        return runs.get((preset, mode, sc))

    made = []
    specs = [
        ('fig8_pid.png', 'Figure 8: PID (Ziegler-Nichols), plant ' + preset, [
            ('pid', 'step_pos', 'depth, +10 m step', 'depth'),
            ('pid', 'step_neg', 'depth, -10 m step', 'depth'),
            ('pid', 'step_pos', 'depth rate, +10 m step', 'depth_rate'),
            ('pid', 'step_pos', 'pitch, +10 m step', 'pitch'),
            ('pid', 'sinusoid', 'trajectory tracking 10 + 5 sin(2 pi t/60)', 'depth')]),
        ('fig9_fuzzy.png', 'Figure 9: fuzzy outer loop, plant ' + preset, [
            ('fuzzy', 'step_pos', 'step, fuzzy without lead', 'depth'),
            ('fuzzy_lead', 'step_pos', 'step, fuzzy with lead', 'depth'),
            ('fuzzy_lead', 'sinusoid', 'sinusoid tracking, fuzzy + lead', 'depth'),
            ('fuzzy_lead', 'disturbance', 'output disturbance at 80 s, fuzzy + lead',
             'depth')]),
    ]
    for fname, title, panels in specs:
        panels = [p for p in panels if get(p[0], p[1]) is not None]
        if not panels:
            continue
        n = len(panels)
        fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(12, 3.2 * ((n + 1) // 2)),
                                 squeeze=False)
        for ax, (mode, sc, ptitle, what) in zip(axes.flat, panels):
            _panel(ax, get(mode, sc), ptitle, what=what)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(os.path.join(out, fname), dpi=90)
        plt.close(fig)
        made.append(fname)
    sin = [(m, get(m, 'sinusoid')) for m in ('pid', 'fuzzy', 'fuzzy_lead')]
    sin = [(m, s) for m, s in sin if s is not None]
    if sin:
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(sin[0][1]['t'], sin[0][1]['depth_setpoint'], 'k--', lw=1, label='reference')
        for m, s in sin:
            ax.plot(s['t'], s['depth'], lw=1.2, label=m)
        ax.invert_yaxis()
        ax.set_xlabel('time [s]')
        ax.set_ylabel('depth [m] (down)')
        ax.set_title(f'Sinusoid tracking by mode, plant {preset}')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, 'fig_sinusoid_modes.png'), dpi=90)
        plt.close(fig)
        made.append('fig_sinusoid_modes.png')
    return made


@functools.lru_cache(maxsize=1)
def _paper_params():
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    from auv_depth_control.parameters.files import find_config
    from auv_depth_control.parameters.schema import load_yaml_params
    return load_yaml_params([find_config('paper.yaml')], 'depth_controller', CONTROLLER_PARAMS)


def _paper_config(**overrides):
    """``paper_controller_config(**overrides)`` with config/paper.yaml parsed once."""
    from auv_depth_control.parameters.controller import controller_from_params
    p = copy.deepcopy(_paper_params())
    for k, v in overrides.items():
        p[k.replace('__', '.')] = v
    return controller_from_params(p)[0]


def _robustness_cases(preset='table1'):
    """[(row, scenario name, Case)] of ``robustness_rows``."""
    from auv_depth_control.model import model_from_preset
    from auv_plant_sim.studies.batch import Case
    from auv_plant_sim.studies.scenarios import ROBUSTNESS_CASES
    out = []
    base = model_from_preset(preset)
    cfgs = {mode: _paper_config(mode=mode) for mode in ('fuzzy_lead', 'fuzzy', 'pid')}
    for case, scale in ROBUSTNESS_CASES.items():
        model = base.scaled(**scale)
        for mode, cfg in cfgs.items():
            r = {'preset': preset, 'case': case, 'mode': mode}
            for sc in ('step_pos', 'sinusoid'):
                out.append((r, sc, Case(PAPER_SCENARIOS[sc], cfg, model)))
    return out


def robustness_rows(preset='table1', runs=None):
    """In-process runs with each plant coefficient x0.7 / x1.3 and all together (+10 m step
    and sinusoid), gains fixed at the nominal tuning. ``runs``: a ``sensitivity.Runs`` (the
    batch path, exact engine: the numbers of ``run_scenario``, test_batch.py)."""
    from auv_plant_sim.studies.sensitivity import Runs
    todo = _robustness_cases(preset)
    mets = (runs or Runs()).get([c for _, _, c in todo], exact=True)
    rows = []
    for (r, sc, _), m in zip(todo, mets):
        if sc == 'step_pos':
            r.update(overshoot_pct=m['overshoot_pct'], settling_time=m['settling_time'],
                     max_abs_delta_s=m['max_abs_delta_s'])
            rows.append(r)
        else:
            r.update(rms_error=m['rms_error'], phase_lag_s=m['phase_lag_s'])
    return rows


def _core_cases(presets=('table1', 'paper_eq8_9')):
    """[(row head, Case)] of ``core_rows``."""
    from auv_depth_control.model import model_from_preset
    from auv_depth_control.tuning import tune
    from auv_plant_sim.studies.batch import Case
    out = []
    for preset in presets:
        zn = tune(preset)
        for tuning in ('table1 gains', 'Z-N for preset'):
            over = {}
            if tuning != 'table1 gains':
                for loop, g in (('inner_pid', zn.inner), ('outer_pid', zn.outer)):
                    for attr in ('kp', 'ki', 'kd', 'derivative_filter'):
                        over[f'{loop}.{attr}'] = float(getattr(g, attr))
            for mode in ('fuzzy_lead', 'fuzzy', 'pid'):
                cfg = _paper_config(mode=mode, **over)
                for sc, scen in PAPER_SCENARIOS.items():
                    out.append(({'preset': f'{preset} ({tuning})', 'mode': mode,
                                 'scenario': sc}, Case(scen, cfg, model_from_preset(preset))))
    return out


def core_rows(presets=('table1', 'paper_eq8_9'), runs=None):
    """In-process runs of the four paper scenarios for every mode on each preset, with the
    default (table1) gains and with both loops re-tuned by Ziegler-Nichols for the preset.
    ``runs``: a ``sensitivity.Runs`` (the batch path, exact engine)."""
    from auv_plant_sim.studies.sensitivity import Runs
    todo = _core_cases(presets)
    mets = (runs or Runs()).get([c for _, c in todo], exact=True)
    return [dict(head, **{k: v for k, v in m.items() if not k.startswith('last_')})
            for (head, _), m in zip(todo, mets)]


def study_parts(out, preset='table1', workers=1):
    """Everything the full report computes in process, apart from the node runs: the
    claims study (``sensitivity.run_space``; its figure and favourable overlay written into
    ``out``), the core-simulator table and the robustness table, with every closed loop in
    two batches (``sensitivity.Runs``). The main job runs this while the node runs go."""
    import time

    from auv_depth_control.model import model_from_preset
    from auv_depth_control.parameters.controller import paper_controller_config
    from auv_plant_sim.studies import sensitivity as sens
    t0 = time.perf_counter()
    runs = sens.Runs(workers)
    runs.want([c for _, c in _core_cases()], exact=True)
    runs.want([c for _, _, c in _robustness_cases()], exact=True)
    space = sens.run_space(paper_controller_config(), model_from_preset(preset),
                           workers=workers, cache_dir=os.path.join(out, 'cache'), runs=runs)
    parts = {'space': space, 'core_rows': core_rows(runs=runs),
             'robustness_rows': robustness_rows(runs=runs)}
    fig = 'fig_claims_space.png'
    sens.figure(space, os.path.join(out, fig))
    sens.favourable_yaml(space['favourable']['point'], os.path.join(out, 'paper_favourable.yaml'))
    parts.update(figure=fig, wall_s=time.perf_counter() - t0, batches=runs.batches,
                 computed=runs.computed, workers=workers)
    return parts


def robustness_table(rows):
    cols = [('overshoot_pct', 'step overshoot [%]'), ('settling_time', 'step settle [s]'),
            ('max_abs_delta_s', 'step max abs delta_s [rad]'), ('rms_error', 'sine RMS [m]'),
            ('phase_lag_s', 'sine lag [s]')]
    lines = ['| case | mode | ' + ' | '.join(c[1] for c in cols) + ' |',
             '|' + '---|' * (2 + len(cols))]
    for r in rows:
        lines.append(f'| {r["case"]} | {r["mode"]} | '
                     + ' | '.join(_fmt(r.get(k)) for k, _ in cols) + ' |')
    return '\n'.join(lines)


def write_metrics(rows, out):
    """metrics.json (every key) and metrics.csv (the report's columns) of ``rows`` in
    ``out``: what check_golden and the README tables read."""
    with open(os.path.join(out, 'metrics.json'), 'w') as f:
        json.dump(rows, f, indent=1, default=float)
    with open(os.path.join(out, 'metrics.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=['preset', 'mode', 'scenario', 'samples']
                           + [k for k, _ in COLUMNS], extrasaction='ignore')
        w.writeheader()
        w.writerows(rows)


# (role in claims.measure_claims, mode, scenario) of the node runs the claims read.
_CLAIM_RUNS = (('pid.project.step', 'pid', 'step_pos'), ('pid.project.sine', 'pid', 'sinusoid'),
               ('fuzzy.step', 'fuzzy', 'step_pos'), ('fuzzy_lead.step', 'fuzzy_lead', 'step_pos'),
               ('fuzzy_lead.sine', 'fuzzy_lead', 'sinusoid'),
               ('fuzzy_lead.dist', 'fuzzy_lead', 'disturbance'))


def claims_section(rows, out, preset='table1', workers=2, parts=None):
    """The answer to the paper: its claims, their measures, this run's numbers and the
    verdicts, and how they depend on what the paper leaves unsaid (``sensitivity``: the grid
    study, its figure, the favourable variant and its cost). Numbers of config/paper.yaml come
    from this run's node runs (``rows``) where they exist, the rest from the core simulator.
    ``parts``: ``study_parts`` already computed for ``out`` (else computed here).
    Returns (markdown lines, figure names)."""
    import time

    from auv_plant_sim.studies import claims as cl
    from auv_plant_sim.studies import sensitivity as sens
    t0 = time.perf_counter()
    study = study_parts(out, preset, workers) if parts is None else parts
    space = study['space']
    m = space['paper']['metrics']
    by = {(r['mode'], r['scenario']): r for r in rows if r['preset'] == preset}
    source = {}
    for role, mode, sc in _CLAIM_RUNS:
        r = by.get((mode, sc))
        parts = role.split('.')
        node = m[parts[0]] if len(parts) == 2 else m[parts[0]][parts[1]]
        if r is not None:
            # The node run's numbers; what it does not measure (the fin's activity over the
            # last minute) stays the core simulator's.
            node[parts[-1]] = dict(node[parts[-1]], **{
                k: v for k, v in r.items() if isinstance(v, (int, float))})
            source[role] = 'node run'
        else:
            source[role] = 'core simulator'
    paper = cl.measure_claims(m)
    fav = cl.measure_claims(space['favourable']['metrics'])
    cs = sens.claim_space(space)
    fig = study['figure']
    held = sum(1 for c in paper.values() if c['holds'])
    md = ["## The paper's claims: verdicts", '',
          f"Of the paper's six claims (its section 5), {held} hold as config/paper.yaml runs "
          'them. Each is tested by the measure stated in its row, against the thresholds '
          'below; "depends" means the verdict changes somewhere in the space of values the '
          'paper does not give (fuzzy scaling gains, lead zero, pole and gain, the sinusoid, '
          'the PID form), tried two at a time around config/paper.yaml '
          f'({len(space["points"])} variants, figure below). PID "project": derivative on the '
          'measurement, back-calculation anti-windup (config/paper.yaml); "textbook": '
          'derivative on the error, clamping (config/paper_textbook_pid.yaml, the form of '
          "MATLAB/Simulink's PID block).", '', cl.thresholds_markdown(), '',
          cl.claims_markdown(paper, cs, fav), '',
          'Sources: ' + ', '.join(f'{k} {v}' for k, v in source.items())
          + '; PID textbook form and the plant cases of claim 5: core simulator (batch path, '
          'auv_plant_sim.studies.batch).', '',
          '### What the paper leaves unsaid', '',
          sens.space_markdown(space), '',
          'Saved as `paper_favourable.yaml` beside this report (an overlay on '
          'config/paper.yaml; the shipped copy is config/paper_favourable.yaml).', '',
          f'![{fig}]({fig})', '',
          f'Study: {space["runs"]} closed-loop runs, '
          + ('read from the cache (same code and inputs)' if space['cached']
             else f'{space["wall_s"]:.1f} s')
          + f'; with the tables below {study["computed"]} distinct runs in {study["batches"]} '
          f'batches on {study["workers"]} process{"es" if study["workers"] > 1 else ""}, '
          f'{study["wall_s"]:.1f} s (while the node runs went, in the main job); this '
          f'section {time.perf_counter() - t0:.1f} s.', '']
    return md, [fig]


def bag_row(bag, s=None):
    """(the metrics row of one paper run's bag, its series ``s``: read when not given)."""
    preset, mode, sc = parse_name(bag)
    s = read_run(bag) if s is None else s
    return {'preset': preset, 'mode': mode, 'scenario': sc, 'bag': bag,
            'samples': int(len(s['t'])), **run_metrics(sc, s)}, s


def write_report(bags, out, robustness=False, extra='', claims=None, workers=2, parts=None,
                 read=None):
    """The report of the paper runs ``bags`` into ``out``. ``claims`` (default: with
    ``robustness``, the full report) puts the verdicts on the paper's claims at the top.
    ``parts``: ``study_parts(out)`` computed beforehand (the main job computes it while the
    node runs go); ``read``: {bag: (row, series)} of ``bag_row`` for bags already read."""
    os.makedirs(out, exist_ok=True)
    read = read or {}
    runs, rows = {}, []
    for b in sorted(bags):
        row, s = read[b] if b in read else bag_row(b)
        runs[(row['preset'], row['mode'], row['scenario'])] = s
        rows.append(row)
    order = {m: i for i, m in enumerate(('fuzzy_lead', 'fuzzy', 'pid'))}
    sorder = {s: i for i, s in enumerate(PAPER_SCENARIOS)}
    rows.sort(key=lambda r: (r['preset'], sorder[r['scenario']], order.get(r['mode'], 9)))
    figs = []
    for preset in sorted({r['preset'] for r in rows}):
        figs += figures(runs, out, preset)
    write_metrics(rows, out)
    md = ['# Paper reproduction report', '']
    full = robustness if claims is None else claims
    if parts is None and (full or robustness):
        parts = study_parts(out, workers=workers)
    if full:
        cmd, cfigs = claims_section(rows, out, workers=workers, parts=parts)
        md += cmd
        figs += cfigs
    md += ['## Metrics', '',
           'Each run: plant_sim, depth_controller, setpoint and recorder (composed in one '
           'process, or one process each with --separate: the same computation) in '
           'simulation-time lockstep; metrics from the recorded bags. Depth positive down.',
           '', metrics_table(rows), '']
    if robustness:
        md += ['## All presets (in-process core simulator)', '',
               'The same scenarios in the in-process simulator (the lockstep tests show it '
               'equals the node runs step for step), on table1 and paper_eq8_9, with the '
               'default gains and with both PID loops re-tuned by Ziegler-Nichols for the '
               'preset (the fuzzy outer loop is never re-tuned).', '',
               metrics_table(parts['core_rows']), '',
               '## Robustness (in-process core simulator, gains fixed)', '',
               'Each plant coefficient scaled by 0.7 and 1.3, one at a time and all together, '
               'preset table1, default gains.', '',
               robustness_table(parts['robustness_rows']), '']
    md += ['## Figures', ''] + [f'![{f}]({f})' for f in figs if f != 'fig_claims_space.png'] \
        + ['']
    if extra:
        md += [extra, '']
    with open(os.path.join(out, 'report.md'), 'w') as f:
        f.write('\n'.join(md))
    return rows, figs


def main(argv=None):
    from auv_depth_control import cli
    from auv_depth_control.progress import Heartbeat
    p = cli.ArgumentParser(prog='report',
                           description='Metrics table and figures from recorded runs.')
    p.add_argument('bags', nargs='+', type=cli.input_path,
                   help='bag folders named <preset>__<mode>__<scenario>')
    p.add_argument('--out', required=True, type=cli.output_dir, help='output folder')
    p.add_argument('--robustness', action='store_true',
                   help='add the robustness table (in-process runs)')
    args = p.parse_args(argv)
    try:
        with Heartbeat('report: reading the bags and drawing the figures'):
            write_report(args.bags, args.out, args.robustness)
    except (ValueError, OSError) as e:
        return cli.error('report', e)
    print(os.path.join(args.out, 'report.md'))
    return 0


if __name__ == '__main__':
    sys.exit(main())

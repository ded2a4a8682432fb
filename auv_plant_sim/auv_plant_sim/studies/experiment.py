"""paper_experiment and experiment: scenarios through the real nodes, then the report.

For each controller mode and scenario it starts plant_sim, depth_controller, setpoint and the
recorder as separate processes (the executables `ros2 run` would start) on a ROS domain of the
run's own, in simulation-time lockstep; waits for the plant to finish the scenario, stops the
others (SIGINT, so the recorder closes its bag), keeps the bag, and finally writes the report
(markdown, CSV, JSON, PNG) into one folder.

``paper_experiment`` runs the paper's scenarios with the paper's files (config/paper.yaml and
sim_lockstep.yaml from the share directory):

    paper_experiment [--out out/paper] [--preset table1] [--modes ...] [--scenarios ...]
                     [--jobs 2] [--domain-base ID]

``experiment`` runs any configuration: a base file (autopilot.yaml by default), the lockstep
overlay, then the user's ``--params-file`` overlays in order (ROS semantics: later files win),
and scenarios from the paper or from ``--scenario-file`` YAML (``scenario_files``). Without
``--modes`` / ``--preset`` the mode and the plant preset are the ones the files configure.

DDS domains: the runs that are at a time (``--jobs``) use the domains ROS_DOMAIN_ID,
ROS_DOMAIN_ID + 1, ... (0, 1, ... when unset), each run one free domain of that pool;
``--domain-base ID`` starts the pool at ID instead. All must lie within 0..232.

    experiment --params-file mine.yaml [--params-file more.yaml] [--scenario-file mine.yaml]
               [--scenarios NAME ...] [--modes ...] [--preset ...] [--out out/experiment]

Reruns: the output folder of a previous run is moved aside at the start, deleted when the new
run succeeded and put back when it failed, so a rerun replaces it and never fails for it.
Each bag holds the run's parameter files, in order, under ``<bag>/run_params/``
(``auv_depth_control.bag.storage.read_run_params``); the plant waits for the recorder by
name (``sim.recorders``), and the bag's metadata says whether the lockstep run is complete.
"""

from concurrent.futures import ThreadPoolExecutor
import os
import queue
import signal
import subprocess
import sys
import time

import yaml

from auv_depth_control import cli
from auv_depth_control.bag.storage import store_run_params
from auv_depth_control.dual_loop import MODES
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PRESETS
from auv_depth_control.parameters.files import find_config
from auv_depth_control.progress import Heartbeat, Progress
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, scenario_parameters

__all__ = ['configured', 'experiment_main', 'main', 'OutputSwap', 'paper_params_files',
           'run_case', 'run_one', 'write_runs_report']


def executable(package, name):
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def _stop(proc, sig, timeout):
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _wait_recorder_ready(log, proc, timeout=30.0):
    """Wait until the recorder has subscribed to the topics that exist before the plant
    starts (it logs each subscription), so that it records the run from its first step."""
    need = ('/state ', '/depth_setpoint ', '/delta_s_cmd ', '/controller_state ')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f'the recorder exited with {proc.returncode}, see {log}')
        with open(log) as f:
            text = f.read()
        if all(f'subscribed {t}' in text for t in need):
            return
        time.sleep(0.05)   # polling another process's log: nothing to spin
    raise RuntimeError(f'the recorder did not subscribe within {timeout} s, see {log}')


class OutputSwap:
    """A rerun replaces the previous output and never fails for it: the previous folder is
    moved aside at the start, deleted once the job succeeded, and put back if it failed (the
    failed run's partial output is then removed)."""

    def __init__(self, out):
        self.out = os.path.abspath(out)
        self.old = None
        if os.path.lexists(self.out):
            head, name = os.path.split(self.out)
            self.old = os.path.join(head, f'.{name}.previous-{os.getpid()}')
            os.rename(self.out, self.old)
        os.makedirs(self.out)

    def commit(self):
        import shutil
        if self.old is not None:
            shutil.rmtree(self.old, ignore_errors=True)
        return self.out

    def abandon(self):
        import shutil
        if self.old is not None:
            shutil.rmtree(self.out, ignore_errors=True)
            os.rename(self.old, self.out)


def paper_params_files():
    """The paper's parameter files, from the installed share directory first."""
    return [find_config('paper.yaml'), find_config('sim_lockstep.yaml')]


def run_one(preset, mode, scenario, out, domain_id, storage='mcap', timeout=300.0,
            composed=True, launcher=None):
    """Run one paper scenario with the paper's files; returns (bag path, wall seconds)."""
    return run_case(f'{preset}__{mode}__{scenario}', PAPER_SCENARIOS[scenario],
                    paper_params_files(), out, domain_id, storage, timeout,
                    plant={'model.preset': preset}, controller={'mode': mode},
                    composed=composed, launcher=launcher)


def run_case(name, scenario, params_files, out, domain_id, storage='mcap', timeout=300.0,
             plant=None, controller=None, ready_timeout=30.0, composed=True, launcher=None):
    """Run ``scenario`` (a Scenario) with ``params_files`` (in order), then the run's own file:
    the scenario's plant and setpoint parameters, ``plant`` and ``controller`` overrides.
    ``composed``: the four nodes in one ``compose`` process (one executor; the same
    computation, see test/test_compose.py), else each in its own process as ``ros2 run``
    starts them. ``ready_timeout``: wall s for the nodes to come up before the plant starts.
    ``launcher``: a ``Launcher`` that forks composed runs from preloaded modules (else each
    run is a new ``compose`` process). Returns (bag path, wall seconds)."""
    bag = os.path.join(out, 'bags', name)
    logs = os.path.join(out, 'logs')
    os.makedirs(logs, exist_ok=True)
    os.makedirs(os.path.dirname(bag), exist_ok=True)
    params = scenario_parameters(scenario)
    params['plant_sim'].update(plant or {})
    params['plant_sim']['sim.wait_for_subscribers'] = 2   # controller and recorder
    params['plant_sim']['sim.recorders'] = 'recorder'     # the lockstep waits for it
    if controller:
        params['depth_controller'] = dict(controller)
    run_yaml = os.path.join(out, 'params', f'{name}.yaml')
    os.makedirs(os.path.dirname(run_yaml), exist_ok=True)
    with open(run_yaml, 'w') as f:
        yaml.safe_dump({n: {'ros__parameters': p} for n, p in params.items()}, f)
    args = ['--ros-args']
    for path in list(params_files) + [run_yaml]:
        args += ['--params-file', path]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = {}
    t0 = time.monotonic()
    if composed:
        _run_composed(name, bag, logs, args, env, storage, timeout, launcher)
        store_run_params(bag, list(params_files) + [run_yaml])
        return bag, time.monotonic() - t0
    try:
        def start(key, cmd):
            log = open(os.path.join(logs, f'{name}.{key}.log'), 'w')
            procs[key] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

        start('recorder', [executable('auv_depth_control', 'recorder'), '--output', bag,
                           '--storage', storage, '--use-sim-time'])
        start('setpoint', [executable('auv_depth_control', 'setpoint')] + args)
        start('controller', [executable('auv_depth_control', 'depth_controller')] + args)
        _wait_recorder_ready(os.path.join(logs, f'{name}.recorder.log'), procs['recorder'],
                             ready_timeout)
        start('plant', [executable('auv_plant_sim', 'plant_sim')] + args)
        plant = procs['plant']
        try:
            plant.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f'{name}: the plant did not finish within {timeout} s') from None
        if plant.returncode != 0:
            raise RuntimeError(f'{name}: plant_sim exited with {plant.returncode}, see {logs}')
    finally:
        # Let the recorder take the last messages, then stop everyone cleanly.
        time.sleep(0.3)
        for key in ('setpoint', 'controller', 'recorder'):
            if key in procs:
                _stop(procs[key], signal.SIGINT, 10.0)
        for p in procs.values():
            _stop(p, signal.SIGTERM, 5.0)
    store_run_params(bag, list(params_files) + [run_yaml])
    return bag, time.monotonic() - t0


# What a composed run imports, loaded once by the launcher's server (``Launcher``).
PRELOAD = ('auv_plant_sim.compose', 'auv_plant_sim.studies.experiment')


def _compose_child(argv, env, log_path):
    """A forked run: ``compose``'s own ``main`` with its output in ``log_path``."""
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    for std in (1, 2):
        os.dup2(fd, std)
    os.close(fd)
    os.environ.clear()
    os.environ.update(env)   # ROS_DOMAIN_ID and the discovery range, read by rclpy.init
    from auv_plant_sim import compose
    sys.argv = list(argv)
    try:
        code = compose.main(list(argv))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
    sys.exit(code)


class Launcher:
    """Starts composed runs as processes forked from one server that has imported the nodes
    (Python's ``forkserver``: a clean single-threaded process, no ROS context before the
    fork), instead of a new interpreter per run: a run then starts without the interpreter
    start and the imports (rclpy, numpy, scipy, rosbags: about 2.5 s of CPU each). Each run
    is still its own process, with its own context, DDS participant and domain, running
    ``compose``'s ``main`` with the arguments ``compose`` would get."""

    def __init__(self, preload=PRELOAD):
        import multiprocessing
        self.ctx = multiprocessing.get_context('forkserver')
        # A child sets up the parent's __main__ from its file (multiprocessing.spawn): the
        # server imports it once instead (a console script or pytest: guarded by __name__).
        self.ctx.set_forkserver_preload(['__main__'] + list(preload))

    @staticmethod
    def usable():
        """Whether runs can be forked here: multiprocessing needs the parent's __main__ to be
        a file or to have none (not ``python - < script``)."""
        main = getattr(sys.modules.get('__main__'), '__file__', None)
        return main is None or os.path.isfile(main)

    def run(self, argv, env, log_path, timeout):
        """Run ``compose`` ``argv`` (argv[0] the program name); returns its exit status;
        after ``timeout`` s it is stopped (SIGINT, then SIGTERM) and TimeoutError raised."""
        proc = self.ctx.Process(target=_compose_child, args=(argv, env, log_path),
                                daemon=True)
        proc.start()
        proc.join(timeout)
        if proc.exitcode is None:
            for sig, wait in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0)):
                if proc.exitcode is None:
                    os.kill(proc.pid, sig)
                    proc.join(wait)
            if proc.exitcode is None:
                proc.kill()
                proc.join()
            raise TimeoutError
        return proc.exitcode


def _run_composed(name, bag, logs, args, env, storage, timeout, launcher=None):
    cmd = [executable('auv_plant_sim', 'compose'), '--nodes', 'plant', 'controller',
           'setpoint', 'recorder', '--record-args', '--output', bag, '--storage', storage,
           '--use-sim-time'] + args
    log_path = os.path.join(logs, f'{name}.compose.log')
    if launcher is not None:
        try:
            code = launcher.run(cmd, env, log_path, timeout)
        except TimeoutError:
            raise RuntimeError(f'{name}: the composed run did not finish within {timeout} s, '
                               f'see {log_path}') from None
        if code != 0:
            raise RuntimeError(f'{name}: compose exited with {code}, see {log_path}')
        return bag
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _stop(proc, signal.SIGINT, 10.0)
            raise RuntimeError(f'{name}: the composed run did not finish within {timeout} s, '
                               f'see {log_path}') from None
        finally:
            _stop(proc, signal.SIGTERM, 5.0)
    if proc.returncode != 0:
        raise RuntimeError(f'{name}: compose exited with {proc.returncode}, see {log_path}')
    return bag


def _domain_arguments(p):
    p.add_argument('--domain-base', type=cli.integer(0, cli.MAX_DOMAIN_ID), default=None,
                   metavar='ID', help='runs at a time use the DDS domains ID, ID + 1, ... '
                   '(default: from ROS_DOMAIN_ID, 0 when unset)')


def _domains(args):
    """A pool of distinct domains, one per run at a time (``cli.domain_ids``); ConfigError."""
    pool = queue.Queue()
    for d in cli.domain_ids(args.jobs, args.domain_base):
        pool.put(d)
    return pool


def main(argv=None):
    p = cli.ArgumentParser(prog='paper_experiment',
                           description="Run the paper's experiment through the nodes.")
    p.add_argument('--out', default=os.path.join('out', 'paper'), type=cli.output_dir)
    p.add_argument('--preset', default='table1', choices=sorted(PRESETS))
    p.add_argument('--modes', nargs='+', default=list(MODES), choices=MODES)
    p.add_argument('--scenarios', nargs='+', default=list(PAPER_SCENARIOS),
                   choices=list(PAPER_SCENARIOS))
    p.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    _domain_arguments(p)
    p.add_argument('--no-robustness', action='store_true')
    p.add_argument('--jobs', type=cli.integer(1, 40), default=2,
                   help='runs at a time (default 2)')
    p.add_argument('--separate', action='store_true',
                   help='each node in its own process (default: the four nodes composed in '
                   'one process, the same computation, faster)')
    args = p.parse_args(argv)
    try:
        domains = _domains(args)
    except ConfigError as e:
        return cli.error('paper_experiment', e)
    swap = OutputSwap(args.out)   # a rerun replaces the previous output
    try:
        return _paper_job(args, domains, swap)
    except BaseException:
        swap.abandon()
        raise


def _start_study(out):
    """The report's in-process part (``report.study_parts``: the claims study and the core
    and robustness tables), in a process of its own that starts now and works while the
    node runs go (forked before any thread of this process starts)."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context('fork'))
    from auv_plant_sim.studies.report import study_parts
    return pool, pool.submit(study_parts, out, workers=1)


def _paper_job(args, domains, swap):
    out = swap.out
    runs = [(m, s) for m in args.modes for s in args.scenarios]
    t_all = time.monotonic()
    full = not args.no_robustness
    study = _start_study(out) if full else None
    launcher = Launcher() if not args.separate and Launcher.usable() else None
    print(f'{len(runs)} runs, {args.jobs} at a time on DDS domains '
          f'{", ".join(map(str, domains.queue))}, bags in {os.path.join(out, "bags")}'
          + ("; the report's in-process study runs beside them" if full else ''),
          flush=True)
    from auv_plant_sim.studies.report import bag_row
    progress = Progress(len(runs), 'paper_experiment runs', stream=sys.stdout, heartbeat=True)
    read = {}

    def one(i):
        mode, sc = runs[i]
        domain = domains.get()
        try:
            bag, wall = run_one(args.preset, mode, sc, out, domain, args.storage,
                                composed=not args.separate, launcher=launcher)
        finally:
            domains.put(domain)
        read[bag] = bag_row(bag)   # read while the other runs go
        dur = PAPER_SCENARIOS[sc].duration
        progress.advance(note=f'[{i + 1:2d}/{len(runs)}] {args.preset} {mode:10s} {sc:12s} '
                              f'{dur:4.0f} s sim in {wall:5.1f} s wall (domain {domain})')
        return bag

    # Runs are independent (a ROS domain each); a run keeps about one core busy. The longest
    # first, so that the last ones to end are short.
    order = sorted(range(len(runs)), key=lambda i: -PAPER_SCENARIOS[runs[i][1]].duration)
    try:
        with progress, ThreadPoolExecutor(max_workers=args.jobs) as pool:
            done = dict(zip(order, pool.map(one, order)))
            bags = [done[i] for i in range(len(runs))]
    except RuntimeError as e:   # a run that failed or did not finish: its log is named
        print(f'paper_experiment: {" ".join(str(e).split())}', file=sys.stderr)
        if study is not None:
            study[0].shutdown(cancel_futures=True)
        swap.abandon()
        return 1
    from auv_plant_sim.studies.report import write_report
    t_runs = time.monotonic() - t_all
    print(f'runs done in {t_runs:.0f} s', flush=True)
    parts = None
    if study is not None:
        with Heartbeat('the in-process study (claims, sensitivity, tables)',
                       stream=sys.stdout):
            parts = study[1].result()
        study[0].shutdown()
        print(f'the in-process study took {parts["wall_s"]:.0f} s ({parts["computed"]} '
              f'closed loops in {parts["batches"]} batches), ended '
              f'{time.monotonic() - t_all:.0f} s into the job', flush=True)
    t_rep = time.monotonic()
    with Heartbeat('writing the report', stream=sys.stdout):
        write_report(bags, out, robustness=full, parts=parts, read=read,
                     extra=f'Experiment wall time: {t_runs:.0f} s for {len(runs)} runs.')
    print(f'report written in {time.monotonic() - t_rep:.1f} s; done in '
          f'{time.monotonic() - t_all:.0f} s; report: {os.path.join(out, "report.md")}')
    swap.commit()
    return 0


def _resolve(name_or_path):
    """A path as given when it exists, else a shipped file by name (share directory first)."""
    return os.path.abspath(name_or_path) if os.path.isfile(name_or_path) \
        else find_config(name_or_path)


def configured(params_files):
    """(mode, preset) that the parameter files configure (schema defaults where unset)."""
    from auv_depth_control.parameters.controller import NODE_PARAMS
    from auv_depth_control.parameters.schema import load_yaml_params
    from auv_plant_sim.params import PLANT_PARAMS
    mode = load_yaml_params(params_files, 'depth_controller', NODE_PARAMS)['mode']
    preset = load_yaml_params(params_files, 'plant_sim', PLANT_PARAMS)['model.preset']
    return mode, preset


def write_runs_report(runs, out, params_files=(), extra=''):
    """Metrics and figures of runs of any scenarios: ``runs`` = [(bag, label, mode,
    Scenario)]. Writes report.md, metrics.csv, metrics.json and fig_runs.png into ``out``."""

    from auv_plant_sim.studies.report import _panel, metrics_table, read_run, write_metrics
    from auv_plant_sim.studies.scenarios import scenario_metrics
    os.makedirs(out, exist_ok=True)
    rows, series, notes = [], [], []
    for bag, label, mode, sc in runs:
        s = read_run(bag)
        d = sc.disturbance
        # The output disturbance is added to the measurement only: the true depth is known.
        s['depth_true'] = s['depth'] - d.output_depth * (s['t'] >= d.output_depth_start)
        try:
            m = scenario_metrics(sc, s)
        except (ValueError, ZeroDivisionError, IndexError) as e:
            m = {}
            notes.append(f'- {sc.name} ({mode}): no metrics: {e}')
        rows.append({'preset': label, 'mode': mode, 'scenario': sc.name, 'bag': bag,
                     'samples': int(len(s['t'])), **m})
        series.append((f'{label} {mode} {sc.name}', s))
    write_metrics(rows, out)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = len(series)
    fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(12, 3.2 * ((n + 1) // 2)), squeeze=False)
    for ax, (title, s) in zip(axes.flat, series):
        _panel(ax, s, title)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'fig_runs.png'), dpi=90)
    plt.close(fig)
    scen = {sc.name: sc for _, _, _, sc in runs}
    md = ['# Experiment report', '',
          'Each run: plant_sim, depth_controller, setpoint and recorder as separate processes '
          'in simulation-time lockstep; metrics from the recorded bags. Depth positive down. '
          'The first column is the run label (the plant preset unless --label is given).', '',
          '## Parameter files (in order; the run files under params/ come last)', '']
    md += [f'- `{p}`' for p in params_files] + ['', '## Scenarios', '']
    md += [f'- `{k}` ({v.kind}, {v.duration:g} s): {v.description or "-"}'
           for k, v in scen.items()]
    md += ['', '## Metrics', '', metrics_table(rows), ''] + notes
    md += ['', '## Figures', '', '![fig_runs.png](fig_runs.png)', '']
    if extra:
        md += [extra, '']
    with open(os.path.join(out, 'report.md'), 'w') as f:
        f.write('\n'.join(md))
    return rows


def experiment_main(argv=None):
    from auv_plant_sim.studies.scenario_files import load_scenarios
    p = cli.ArgumentParser(
        prog='experiment',
        description='Run any configuration through the nodes (simulation-time lockstep), record '
                    'each run and report.')
    p.add_argument('--params-file', action='append', default=[], metavar='YAML',
                   help='ROS parameter file laid over the base, in order (repeatable)')
    cli.add_override_argument(p, 'NODE is plant_sim, setpoint or depth_controller (may be '
                              'left out when only one has NAME); laid over the files')
    p.add_argument('--base', default='autopilot.yaml',
                   help='first parameter file: a path, or a shipped name (default autopilot.yaml)')
    p.add_argument('--scenario-file', action='append', default=[], metavar='YAML',
                   type=cli.input_file,
                   help='scenarios (see auv_plant_sim.studies.scenario_files); repeatable')
    p.add_argument('--scenarios', nargs='+', help='names to run (default: those of the '
                   "scenario files, else the paper's)")
    p.add_argument('--modes', nargs='+', choices=MODES,
                   help='one run per mode (default: the mode the files configure)')
    p.add_argument('--preset', choices=sorted(PRESETS),
                   help='plant preset (default: the one the files configure)')
    p.add_argument('--label', help='first part of the bag names (default: the preset)')
    p.add_argument('--out', default=os.path.join('out', 'experiment'), type=cli.output_dir)
    p.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    _domain_arguments(p)
    p.add_argument('--jobs', type=cli.integer(1, 40), default=1,
                   help='runs at a time (default 1)')
    p.add_argument('--timeout', type=cli.number(1.0, 7 * 86400.0, unit='s'), default=600.0,
                   help='wall s per run (1 s to 7 days)')
    p.add_argument('--ready-timeout', type=cli.number(1.0, 3600.0, unit='s'), default=60.0,
                   help='wall s for the nodes to start before the plant (default 60)')
    p.add_argument('--separate', action='store_true',
                   help='each node in its own process (default: composed in one process)')
    args = p.parse_args(argv)
    try:
        files = [_resolve(args.base), find_config('sim_lockstep.yaml')] + \
            [_resolve(f) for f in args.params_file]
        own = load_scenarios(args.scenario_file)
        known = {**PAPER_SCENARIOS, **own}
        names = args.scenarios or list(own or PAPER_SCENARIOS)
        missing = [n for n in names if n not in known]
        if missing:
            raise ConfigError(f'unknown scenarios {missing}; known: {sorted(known)}')
        from auv_depth_control.parameters.schema import check_params_file
        from auv_plant_sim.studies.simulate import NODES
        for path in files:   # each file checked as the nodes check it at start
            for node, specs in NODES.items():
                check_params_file(path, node, specs)
        overrides = cli.resolve_overrides(args.params, NODES)
        mode, preset = configured(files)
        mode = overrides['depth_controller'].get('mode', mode)
        preset = overrides['plant_sim'].get('model.preset', preset)
    except (ConfigError, FileNotFoundError, OSError, yaml.YAMLError) as e:
        return cli.error('experiment', e)
    preset = args.preset or preset
    label = args.label or preset
    if '__' in label or '/' in label or not label:
        return cli.error('experiment', f'--label {label!r}: must be non-empty, without "__" '
                         'or "/"')
    try:
        domains = _domains(args)
    except ConfigError as e:
        return cli.error('experiment', e)
    modes = args.modes or [mode]
    plant = {'model.preset': args.preset} if args.preset else None
    cases = [(m, n) for m in modes for n in names]
    swap = OutputSwap(args.out)   # a rerun replaces the previous output
    out = swap.out
    if args.params:   # the -p values: one more parameter file, after the user's
        path = os.path.join(out, 'params', 'overrides.yaml')
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, 'w') as f:
            yaml.safe_dump({n: {'ros__parameters': v} for n, v in overrides.items() if v}, f)
        files.append(path)
    print(f'{len(cases)} runs with {", ".join(files)} on DDS domains '
          f'{", ".join(map(str, domains.queue))}; bags in {os.path.join(out, "bags")}',
          flush=True)
    t_all = time.monotonic()
    progress = Progress(len(cases), 'experiment runs', stream=sys.stdout, heartbeat=True)

    def one(i):
        m, n = cases[i]
        domain = domains.get()
        try:
            bag, wall = run_case(f'{label}__{m}__{n}', known[n], files, out, domain,
                                 args.storage, args.timeout, plant=plant,
                                 controller={'mode': m} if args.modes else None,
                                 ready_timeout=args.ready_timeout, composed=not args.separate)
        finally:
            domains.put(domain)
        progress.advance(note=f'[{i + 1:2d}/{len(cases)}] {label} {m:10s} {n:12s} '
                              f'{known[n].duration:4.0f} s sim in {wall:5.1f} s wall '
                              f'(domain {domain})')
        return bag, label, m, known[n]

    try:
        with progress, ThreadPoolExecutor(max_workers=args.jobs) as pool:
            runs = list(pool.map(one, range(len(cases))))
    except RuntimeError as e:   # a run that failed or did not finish: its log is named
        print(f'experiment: {" ".join(str(e).split())}', file=sys.stderr)
        swap.abandon()
        return 1
    with Heartbeat('writing the report', stream=sys.stdout):
        write_runs_report(runs, out, files,
                          extra=f'Experiment wall time: {time.monotonic() - t_all:.0f} s for '
                                f'{len(runs)} runs.')
    print(f'done; report: {os.path.join(out, "report.md")}')
    swap.commit()
    return 0


if __name__ == '__main__':
    sys.exit(main())

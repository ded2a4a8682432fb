"""replay_check: recompute a recorded lockstep run's stern-plane commands and compare.

    replay_check BAG [--params-file config/autopilot.yaml [--params-file ...]]
                 [-p NAME:=VALUE ...] [--tolerance 1e-9] [--namespace NS] [--node NAME]

Reads the run's ``state`` (DepthPlaneState), ``depth_setpoint`` (DepthSetpoint) and
``delta_s_cmd`` (SternPlaneCommand) from the bag (found by type, or under ``--namespace``) and
feeds state and setpoint, in recorded order, into a fresh ``Autopilot`` built like the node
builds it: ``controller_from_params`` on the ``depth_controller`` block of the parameter files
(in order, each over the previous) merged over the schema defaults, period ``1/rate_hz``.
The controller node's lockstep rule is reproduced: one step per state sample, once the setpoint
with the same stamp is in; a re-sent state (same stamp) does not step again; a rejected state
does not step. Sample stamps serve as arrival times, so the watchdog never sees stale data.

Each recomputed delta_s is compared with the first recorded command of the same stamp. Exit 0
when at least one command was compared, every step has its recorded command and the largest
absolute difference is <= ``--tolerance`` (rad); 1 otherwise; 2 when the bag or the parameters
cannot be used. Messages are decoded with a rosbags typestore made only from the definitions
stored in the bag: auv_interfaces need not be installed. A message that does not decode
(garbage bytes, a truncated record) is counted, skipped and named in one line of the report
(topic, bag time, reason): the check goes on with the rest and fails. Data a damaged MCAP
cannot give (a chunk that does not parse or does not hold what its index lists) is named by
topic, count and bag time range, and the check fails with "data lost in the bag" (not as a
controller mismatch: every step after a lost state or setpoint differs).

The parameters: the ``--params-file`` files when given; otherwise the run's own files stored
with the bag in ``<bag>/run_params/NN_<name>`` (written by the main job's ``experiment`` and by
``simulation.launch.py record:=true``), so that a bag needs no second source of truth; the
schema defaults only when neither exists (said in the report). A bag whose states and
setpoints never share a stamp (a wall-clock run: trigger timer or event) cannot be replayed
step for step: the report says so instead of "compared 0".

The recording must start before the controller's first step (a fresh Autopilot cannot
reproduce a controller that already had history), and commands the live node sent from its
watchdog (stale data) are not reproduced: they show as recorded commands without a step.
"""

from dataclasses import dataclass, field
import math
import os
import sys

import yaml

from auv_depth_control import cli
from auv_depth_control.autopilot import Autopilot
from auv_depth_control.bag.definitions import typestore_from_connections
from auv_depth_control.bag.storage import lost_data, open_reader
from auv_depth_control.exceptions import BagError, ConfigError
from auv_depth_control.lockstep import LockstepPairing
from auv_depth_control.parameters.controller import (
    controller_from_params,
    CONTROLLER_PARAMS,
)
from auv_depth_control.parameters.schema import check_value, load_yaml_params

__all__ = ['TOPIC_TYPES', 'ReplayResult', 'controller_params', 'replay_bag', 'run_params_files',
           'main']

# role -> (relative topic name, message type)
TOPIC_TYPES = {
    'state': ('state', 'auv_interfaces/msg/DepthPlaneState'),
    'setpoint': ('depth_setpoint', 'auv_interfaces/msg/DepthSetpoint'),
    'command': ('delta_s_cmd', 'auv_interfaces/msg/SternPlaneCommand'),
}


@dataclass
class ReplayResult:
    states: int = 0               # state messages read
    rejected_states: int = 0      # refused by Autopilot.on_state (never stepped)
    resent_states: int = 0        # same stamp again (the plant re-sent): no new step
    setpoints: int = 0
    refused_setpoints: int = 0
    commands: int = 0             # recorded delta_s_cmd messages
    steps: int = 0                # recomputed steps
    compared: int = 0             # steps with a recorded command of the same stamp
    missing: int = 0              # steps without one
    unmatched_commands: int = 0   # recorded command stamps without a step (watchdog, ...)
    conflicting_stamps: int = 0   # stamps recorded with several different delta_s
    bad_messages: int = 0         # messages that did not decode (skipped)
    first_bad: str = ''           # the first of them: topic, bag time, reason
    max_abs_diff: float = 0.0
    worst_stamp: float = math.nan
    diffs: list = field(default_factory=list, repr=False)   # (stamp s, replayed, recorded)
    params_source: str = ''       # where the controller parameters came from
    final_unrecorded: bool = False   # the last step's command is not in the bag (run ended)
    lost: list = field(default_factory=list)   # storage.Lost: what a damaged bag cannot give

    def passed(self, tolerance):
        return (self.compared > 0 and self.missing == 0 and self.bad_messages == 0
                and not self.lost and self.max_abs_diff <= tolerance)

    def reason(self, tolerance):
        """Why the check failed ('' when it passed), in words a user can act on."""
        if self.passed(tolerance):
            return ''
        if self.lost:
            # Lost states or setpoints change every step after them: not a controller mismatch.
            per_topic = {}
            for lost in self.lost:
                per_topic[lost.topic] = per_topic.get(lost.topic, 0) + lost.count
            return 'data lost in the bag: ' + ', '.join(
                f'{topic} {n} messages' for topic, n in per_topic.items())
        if self.bad_messages:
            return 'messages that do not decode'
        if self.states == 0 or self.setpoints == 0:
            return 'the bag holds no state or no setpoint messages'
        if self.steps == 0:
            return ('no state has a setpoint of the same stamp: a wall-clock run (trigger timer '
                    'or event) is not replayable step for step; record a simulation-time '
                    'lockstep run (clock:=sim, config/sim_lockstep.yaml)')
        if self.compared == 0:
            return 'no recorded command has the stamp of a replayed step'
        if self.missing:
            return (f'{self.missing} steps have no recorded command (the recording started '
                    'late or lost messages)')
        return (f'the replayed commands differ by up to {self.max_abs_diff:.3e} rad: other '
                f"parameters than the run's ({self.params_source}) or another controller "
                'version')

    def report(self, tolerance):
        verdict = 'PASS' if self.passed(tolerance) else 'FAIL'
        why = self.reason(tolerance)
        return '\n'.join((
            *([f'parameters: {self.params_source}'] if self.params_source else []),
            f'states {self.states} (rejected {self.rejected_states}, re-sent '
            f'{self.resent_states}), setpoints {self.setpoints} (refused '
            f'{self.refused_setpoints}), recorded commands {self.commands}',
            f'steps {self.steps}, compared {self.compared}, steps without a recorded command '
            f'{self.missing}, recorded stamps without a step {self.unmatched_commands}, '
            f'stamps with conflicting commands {self.conflicting_stamps}'
            + ("; the final state's command is not in the bag (the run ended first: not "
               'compared)' if self.final_unrecorded else ''),
            f'max |delta_s replayed - recorded| = {self.max_abs_diff:.3e} rad'
            + (f' at t = {self.worst_stamp:.3f} s' if self.compared else ''),
            *(f'lost: {lost}' for lost in self.lost),
            *([f'{self.bad_messages} messages could not be decoded and were skipped '
               f'(first: {self.first_bad})'] if self.bad_messages else []),
            f'{verdict} (tolerance {tolerance:g} rad)' + (f': {why}' if why else '')))


def controller_params(param_files, node='depth_controller', overrides=()):
    """The node's parameter values: schema defaults, then the ``node`` block of each file,
    then ``NAME:=VALUE`` overrides (YAML values); each checked against its schema entry."""
    p = load_yaml_params(param_files, node, CONTROLLER_PARAMS)
    specs = {s.name: s for s in CONTROLLER_PARAMS}
    for item in overrides:
        name, sep, text = item.partition(':=')
        if not sep or name not in specs:
            raise ConfigError(f'{item}: expected NAME:=VALUE with a controller parameter NAME')
        p[name] = yaml.safe_load(text)
    return {name: check_value(specs[name], v) for name, v in p.items()}


RUN_PARAMS_DIR = 'run_params'   # as bag.storage.store_run_params writes it


def run_params_files(bag):
    """The run's parameter files stored with the bag (``<bag>/run_params/NN_<name>``, in the
    order the nodes got them), [] when none."""
    root = bag if os.path.isdir(bag) else os.path.dirname(os.path.abspath(bag))
    d = os.path.join(root, RUN_PARAMS_DIR)
    if not os.path.isdir(d):
        return []
    return [os.path.join(d, n) for n in sorted(os.listdir(d))
            if '_' in n and os.path.isfile(os.path.join(d, n))]


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _sec(ns):
    """Seconds as the node computes them (plant_sim_node.stamp_to_sec: sec + nanosec 1e-9)."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return sec + nanosec * 1e-9


def _find(connections, namespace):
    found = {}
    for role, (name, msgtype) in TOPIC_TYPES.items():
        if namespace is not None:
            topic = namespace.rstrip('/') + '/' + name
            cands = [c for c in connections if c.topic == topic and c.msgtype == msgtype]
        else:
            cands = [c for c in connections if c.msgtype == msgtype]
        topics = sorted({c.topic for c in cands})
        if len(topics) != 1:
            where = f' under {namespace!r}' if namespace is not None else ''
            raise BagError(f'expected one {msgtype} topic{where}, found {topics or "none"}'
                           + ('' if namespace is not None or not topics
                              else ': choose one with --namespace'))
        found[role] = [c for c in cands if c.topic == topics[0]]
    return found


def replay_bag(bag, params, namespace=None):
    """Replay ``bag`` through a fresh Autopilot built from ``params`` (a complete flat dict)."""
    cfg, settings = controller_from_params(params)
    ap = Autopilot(cfg, settings, 1.0 / params['rate_hz'])
    res = ReplayResult()
    recorded = {}     # stamp ns -> [delta_s, ...]
    replayed = {}     # stamp ns -> delta_s
    pairing = LockstepPairing()
    with open_reader(bag) as reader:
        res.lost = lost_data(reader)
        roles = _find(reader.connections, namespace)
        conns = [c for cs in roles.values() for c in cs]
        store = typestore_from_connections(conns)
        role_of = {c.id: role for role, cs in roles.items() for c in cs}

        def step(stamp):
            if stamp is not None:
                replayed[stamp] = ap.step(_sec(stamp)).delta_s
                res.steps += 1

        for conn, t_bag, data in reader.messages(conns):
            role = role_of[conn.id]
            try:
                m = store.deserialize_cdr(data, conn.msgtype)
                stamp = _ns(m.header.stamp)
            except Exception as e:   # noqa: BLE001 - any decoding failure of foreign bytes
                res.bad_messages += 1
                if not res.first_bad:
                    reason = ' '.join(str(e).split()) or type(e).__name__
                    res.first_bad = (f'{conn.topic} at bag time {t_bag * 1e-9:.9f} s, '
                                     f'{len(data)} bytes: {type(e).__name__}: {reason}'[:300])
                continue
            if role == 'command':
                res.commands += 1
                recorded.setdefault(stamp, []).append(m.delta_s)
            elif role == 'state':
                res.states += 1
                if pairing.is_answered(stamp) or pairing.is_pending(stamp):
                    res.resent_states += 1
                    continue
                t = _sec(stamp)
                speed = m.speed if getattr(m, 'has_speed', False) else None
                if ap.on_state(t, m.depth, m.depth_rate, m.pitch, m.pitch_rate, t, None, speed,
                               clock=t):   # lockstep: the node's clock is the stamps' time
                    res.rejected_states += 1
                    continue
                step(pairing.offer_state(stamp))
            else:
                res.setpoints += 1
                t = _sec(stamp)
                if ap.on_setpoint(m.depth, m.depth_rate if m.has_depth_rate else None, t):
                    res.refused_setpoints += 1
                    continue
                step(pairing.offer_setpoint(stamp))
    last = max(replayed) if replayed else None
    for stamp, delta in sorted(replayed.items()):
        if stamp not in recorded:
            if stamp == last:
                # The run's final state: the plant has ended and nobody waits for its answer;
                # the recorder may close before that command arrives.
                res.final_unrecorded = True
                continue
            res.missing += 1
            continue
        ref = recorded[stamp][0]
        diff = abs(delta - ref)
        if math.isnan(diff):
            diff = math.inf
        res.compared += 1
        res.diffs.append((_sec(stamp), delta, ref))
        if diff > res.max_abs_diff or res.compared == 1:
            res.max_abs_diff, res.worst_stamp = diff, _sec(stamp)
    res.unmatched_commands = len(recorded.keys() - replayed.keys())
    res.conflicting_stamps = sum(len(set(v)) > 1 for v in recorded.values())
    return res


def _check_node_block(files, node):
    """ConfigError when parameter files are given and none of them has a block for ``node``
    (a misspelt --node would silently run on the schema defaults)."""
    from auv_depth_control.parameters.schema import _applies
    if not files:
        return
    for path in files:
        with open(path) as f:
            doc = yaml.safe_load(f)
        if isinstance(doc, dict) and any(_applies(str(k), node) for k in doc):
            return
    raise ConfigError(f'--node {node}: no block for it in {", ".join(files)}')


def _parser():
    p = cli.ArgumentParser(prog='replay_check', description=__doc__.split('\n\n')[0])
    p.add_argument('bag', type=cli.input_path, help='bag directory (or .db3 / .mcap file)')
    p.add_argument('--params-file', action='append', default=[], metavar='YAML',
                   type=cli.input_file,
                   help='ROS parameter file; repeat to overlay (e.g. autopilot.yaml, then '
                        'sim_lockstep.yaml)')
    cli.add_override_argument(p, 'a controller parameter ([NODE:] is the --node name)')
    p.add_argument('--node', default='depth_controller',
                   help='node name whose block the files are read for')
    p.add_argument('--namespace', default=None, type=cli.ros_name('namespace'),
                   help="namespace of the run's topics (default: find them by type)")
    p.add_argument('--tolerance', type=cli.nonnegative(1.0, 'rad'), default=1e-9,
                   metavar='RAD', help='largest allowed |replayed - recorded| delta_s')
    p.add_argument('-v', '--verbose', action='store_true',
                   help='print every compared command')
    return p


def main(args=None):
    opts = _parser().parse_args(sys.argv[1:] if args is None else args)
    try:
        files = opts.params_file or run_params_files(opts.bag)
        _check_node_block(files, opts.node)
        over = cli.resolve_overrides(opts.params, {opts.node: CONTROLLER_PARAMS}, opts.node)
        params = controller_params(files, opts.node)
        params.update(over[opts.node])
        params = {name: check_value(spec, params[name]) for name, spec in
                  ((s.name, s) for s in CONTROLLER_PARAMS)}
    except (ConfigError, OSError, yaml.YAMLError) as e:
        return cli.error('replay_check', ' '.join(str(e).split()))
    try:
        res = replay_bag(opts.bag, params, opts.namespace)
        if opts.params_file:
            res.params_source = 'given: ' + ', '.join(opts.params_file)
        elif files:
            res.params_source = 'stored with the bag: ' + ', '.join(
                os.path.basename(f) for f in files)
        else:
            res.params_source = ('schema defaults (the bag stores no parameter files: give '
                                 '--params-file)')
        if opts.params:
            res.params_source += '; overrides ' + ' '.join(o.text for o in opts.params)
    except (BagError, ConfigError, OSError, yaml.YAMLError) as e:
        print(f'replay_check: {e}', file=sys.stderr)
        return 2
    if opts.verbose:
        for t, a, b in res.diffs:
            print(f'{t:12.3f}  {a: .12f}  {b: .12f}  {a - b: .3e}')
    print(f'replay_check: {opts.bag}')
    print(res.report(opts.tolerance))
    return 0 if res.passed(opts.tolerance) else 1


if __name__ == '__main__':
    sys.exit(main())

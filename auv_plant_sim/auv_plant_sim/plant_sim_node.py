"""plant_sim: the depth-plane simulator as a ROS 2 node.

Subscribes ``delta_s_cmd`` (auv_interfaces/SternPlaneCommand, last value held) and publishes
``state`` (auv_interfaces/DepthPlaneState) and, with ``fin_feedback.enabled``, the measured
stern-plane angle on ``joint_states`` (sensor_msgs/JointState: name [stern_plane], position
rad, velocity rad/s, stamped as the state; auv_plant_sim/fin_encoder.py), just before each
state. ``actuator.stuck_after`` makes the fin stick from that time on (a fault to test with).

The node stands in for the actuator driver: a command that is not finite or lies beyond the
mechanical range (|delta_s| > pi/2 rad) is refused (counted in ``refused_commands``, logged,
the previous command stays in force); the others go through the actuator model
(``actuator.limit``, ``rate_limit``, ``time_constant``; defaults of a real stern plane:
0.4 rad, 0.5 rad/s, 0.1 s) and, in wall-clock mode, the ``actuator.command_timeout`` (0.5 s).
In simulation-time lockstep a refused command still answers its step (the previous command is
held for it), so the run goes on.

- ``sim.clock_mode: wall``: a timer integrates at ``sim.rate_hz`` in real time and publishes
  the state at ``sim.publish_rate_hz``.
- ``sim.clock_mode: sim``: the node owns simulation time. It publishes ``/clock`` and the state
  at t_k, waits for the command stamped t_k, then integrates one publish period and repeats,
  as fast as the loop allows: a run does not depend on machine load. If no command for t_k
  arrives within ``sim.lockstep_timeout`` (wall s) it re-sends /clock and the state, up to
  three times (for ever before the first answer), then steps with the last command held (a
  dead controller does not stop the world). It starts once ``sim.wait_for_subscribers``
  subscribers take the state, a controller publishes delta_s_cmd, someone takes /clock and
  every state and /clock subscription in the graph is matched (for at most the lockstep
  timeout), so each reader gets t_0 once. Before the first answer t_0 is offered again at
  once to a reader that matched after it was sent, else only after the lockstep timeout.
- Lossless recording in sim-time mode: the plant waits for the lockstep participants named in
  ``sim.recorders`` (recorders, test probes; ``compose`` adds its own recorder). Each publishes
  on ``recorder_progress`` (std_msgs/Header: its node name, the last instant it holds every
  lockstep message of; -1 s until it is matched with every publisher). Reports from a name not
  in the list, a negative stamp after the start, a stamp older than the participant's last
  (out of order) or later than the last state published are refused (counted in
  ``refused_progress``, a WARN every 2 s). The plant starts once each participant reports
  matched and the graph shows a node of that name publishing on ``recorder_progress``, and
  steps past t_k only while each holds t_{k - RECORDER_WINDOW}; the publishers' history (100
  samples, /clock included) is deeper than that window, so a participant that falls behind
  slows the simulation and loses nothing. A participant that stalls the plant gets a WARN
  every second; after ``sim.recorder_stall_limit`` wall seconds (waiting to start included)
  the plant stops the run with an ERROR and exit status 1. At the end of a run the plant
  publishes ``lockstep_end`` (std_msgs/Header, reliable, transient local: the last instant,
  frame_id ``complete`` or ``incomplete: <reason>``), which the recorder stores in the bag's
  metadata.
"""

import math
import sys
import time

from builtin_interfaces.msg import Time
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from auv_depth_control.cdr import fast_callback
from auv_depth_control.cdr_encode import fast_publish
from auv_depth_control.lockstep import LockstepParticipants, ProgressRefused
from auv_depth_control.parameters.ros import ParameterSet
from auv_depth_control.runtime import (
    CONTROL_QOS,
    LOCKSTEP_END_QOS,
    ns_to_stamp,
    run_node,
    set_stamp,
    stamp_to_ns,
    stamp_to_sec,
    Throttle,
)
from auv_depth_control.sources import SourceProbe
from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand
from auv_plant_sim.fin_encoder import encoder_from_params, FinEncoder
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.remus import plant_for

MECHANICAL_RANGE = math.pi / 2   # rad: no stern plane turns further; beyond = a bad command
RECORDER_WINDOW = 10   # steps a recorder may lag behind the plant (< the history of 100)


def participant_names(node, text):
    """``sim.recorders`` (comma-separated, relative to ``node``'s namespace) as FQNs."""
    ns = node.get_namespace().rstrip('/')
    return [n if n.startswith('/') else f'{ns}/{n}' for n in
            (x.strip() for x in text.split(',')) if n]


class PlantSimNode(Node):
    PARAMS = PLANT_PARAMS   # run_node checks the parameter files against these first
    BUILD = staticmethod(plant_from_params)

    def __init__(self, **kwargs):
        super().__init__('plant_sim', **kwargs)
        self.params = ParameterSet(self, PLANT_PARAMS, self._build, lambda built: None)
        p = self.params.values
        self.sim_mode = p['sim.clock_mode'] == 'sim'
        self.period = 1.0 / p['sim.publish_rate_hz']
        rate = p['sim.publish_rate_hz'] if self.sim_mode else p['sim.rate_hz']
        self.substeps = max(1, int(round(rate / p['sim.publish_rate_hz'])))
        model, actuator, disturbance, noise, x0 = self.params.built
        self._measured = None   # (plant, t, measurement) last published
        self.plant = plant_for(model, self.period / self.substeps, actuator, disturbance,
                                     noise, x0)
        self.duration = p['sim.duration']
        self.lockstep_timeout = p['sim.lockstep_timeout']
        self.command = 0.0
        self.commands_received = 0
        self.refused_commands = 0
        self._refused_warn = Throttle(2.0)
        self.command_timeout = p['actuator.command_timeout']
        self.failsafe_command = p['actuator.failsafe_command']
        self._last_command_wall = time.monotonic()
        self._timed_out = False
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        # The per-step publications go out as CDR bytes packed by cdr_encode (rclpy's
        # conversion of each message to C was a third of a publication's CPU).
        self._send_state = fast_publish(self.state_pub)
        # Fin feedback (sensor_msgs/JointState, ros2_control's joint states): the measured
        # stern-plane angle, published just before each state with the same stamp.
        encoder = encoder_from_params(p)
        self.encoder = FinEncoder(encoder) if encoder.enabled else None
        self.joint_pub = None if self.encoder is None else \
            self.create_publisher(JointState, 'joint_states', CONTROL_QOS)
        self._send_joint = None if self.joint_pub is None else fast_publish(self.joint_pub)
        self._joint_msg = None if self.encoder is None else JointState(
            name=[self.encoder.config.joint_name], position=[0.0], velocity=[0.0])
        self._state_msg = DepthPlaneState()
        self._state_msg.header.frame_id = 'base_link_frd'   # marine convention: FRD body
        self._stamp, self._clock_msg = Time(), Clock()
        # Called with each lockstep instant's stamp before it is published (compose sets the
        # nodes' sim-time clocks here) and after its state is (compose's setpoint trigger).
        self.time_hooks, self.after_state_hooks = [], []
        # Two controllers at once (told apart by what they send: auv_depth_control.sources)
        # are an error: logged at once, counted in ``command_sources``; a silent one stops
        # counting after the window (checked every 0.1 s).
        # Only the controller live for longest is followed: another's commands are dropped
        # undecoded and counted (``other_controller_commands``).
        self.command_sources = 0
        self.other_controller_commands = 0
        self._sources_warn = Throttle(2.0)
        self.source_probe = SourceProbe(('delta_s_cmd',), self._command_sources)
        cb, raw = fast_callback(SternPlaneCommand, self._on_command)   # raw, cdr.py decodes
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self.source_probe.callback(
            'delta_s_cmd', cb, exclusive=True, refused=self._other_controller), CONTROL_QOS,
            raw=raw)
        self.create_timer(0.1, self.source_probe.check_expired,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self.done = False
        if self.sim_mode:
            # Reliable, keep last 100 (not the system default's 10): a recorder behind by up
            # to RECORDER_WINDOW steps still gets every tick.
            self.clock_pub = self.create_publisher(Clock, '/clock', CONTROL_QOS)
            self._send_clock = fast_publish(self.clock_pub)
            self.end_pub = self.create_publisher(Header, 'lockstep_end', LOCKSTEP_END_QOS)
            self.participants = LockstepParticipants(
                participant_names(self, p['sim.recorders']))
            self.stall_limit = p['sim.recorder_stall_limit']
            self._refused_progress_warn = Throttle(2.0)
            self._deferred = None   # wall time an advance started waiting for a participant
            self._next_stall_warn = None
            self._start_wait = None
            self.finished = False   # sim.duration reached (done once the participants have it)
            self.done_future = None  # compose / run_node: completed when the run ends
            self.clock_readers = 1   # /clock subscribers to start with (0: compose, in process)
            self.aborted = None     # why the run was stopped before its end
            self.create_subscription(Header, 'recorder_progress', self._on_progress,
                                     CONTROL_QOS)
            self._sent_wall = time.monotonic()
            self._resends = 0
            self._timed_out_once = False   # the lockstep timeout seen once, not acted on
            self._offered_to = (0, 0)   # matched (state, /clock) readers when t_0 was sent
            self._graph_wait = None     # wall time the start began waiting for graph matches
            self._wait_for = p['sim.wait_for_subscribers']
            self.started = False
            self.create_timer(0.01, self._lockstep_watch)
        else:
            self._step_count = 0
            self.create_timer(self.period / self.substeps, self._wall_step)
        self.get_logger().info(
            f'plant {model.name} ({p["sim.clock_mode"]} clock), state every {self.period} s')

    def _other_controller(self):
        self.other_controller_commands += 1

    def _command_sources(self, topic, n):
        self.command_sources = n
        if n > 1:
            if self._sources_warn.ready():
                self.get_logger().error(
                    f'{n} controllers publish on {topic} at once: following the one live for '
                    f'longest, refusing the others ({self.other_controller_commands} '
                    'commands so far)')
        elif n == 1 and self.source_probe.trackers[topic].writers_seen > 1:
            self.get_logger().info(f'one controller on {topic} again')

    @staticmethod
    def _build(values):
        return plant_from_params(values)

    def _now_stamp(self):
        if self.sim_mode:
            return set_stamp(self._stamp, self._t_ns())
        return self.get_clock().now().to_msg()

    def _publish(self):
        # One sensor sample per instant: a re-sent state (lockstep: no answer in time, or t_0
        # offered again at the start) repeats the measurement of its stamp; measuring again
        # would draw new noise, and every later sample would differ from ``simulate``'s.
        t = self.plant.t
        if self._measured is None or self._measured[0] is not self.plant or \
                self._measured[1] != t:
            self._measured = (self.plant, t, self.plant.measure())
        m = self._measured[2]
        stamp = self._now_stamp()
        if self.sim_mode:
            for hook in self.time_hooks:   # compose: the nodes' sim-time clocks, in process
                hook(stamp)
            self._clock_msg.clock = stamp
            self._send_clock(self._clock_msg)
        if self.encoder is not None:
            fin = self.encoder.read(self.plant.t, self.plant.delta_s)
            js = self._joint_msg   # one message, refilled in place
            js.header.stamp = stamp
            js.position[0], js.velocity[0] = fin.position, fin.velocity
            self._send_joint(js)
        msg = self._state_msg   # one message, refilled: publish() serializes it at once
        msg.header.stamp = stamp
        msg.depth, msg.depth_rate = m.depth, m.depth_rate
        msg.pitch, msg.pitch_rate = m.pitch, m.pitch_rate
        msg.has_speed, msg.speed = True, float(m.speed)
        self._send_state(msg)
        if self.sim_mode:
            for hook in self.after_state_hooks:   # compose: the setpoint, after the state
                hook(stamp)                       # (the order /clock gave it)

    def add_participant(self, name):
        """Wait for the node ``name`` (FQN) too (compose adds its recorder)."""
        self.participants.add(name)

    @property
    def refused_progress(self):
        return self.participants.refused if self.sim_mode else 0

    def _advance(self):
        if self.finished:
            return
        if self.sim_mode and not self._participants_hold(
                self._t_ns() - RECORDER_WINDOW * self._period_ns()):
            return   # _on_progress or _lockstep_watch advances once they caught up
        self._deferred = None
        for _ in range(self.substeps):
            self.plant.step(self.command)
        if self.duration > 0.0 and self.plant.t >= self.duration - 1e-9:
            if self.sim_mode:
                self.finished = True
            else:
                self.done = True
            wall = time.monotonic() - self._start_wall
            self.get_logger().info(f'{self.plant.t:.2f} s simulated in {wall:.2f} s wall '
                                   f'({self.plant.t / wall:.1f}x real time)')
        self._publish()
        self._sent_wall = time.monotonic()
        self._resends = 0

    def _t_ns(self):
        return int(round(self.plant.t * 1e9))

    def _period_ns(self):
        return int(round(self.period * 1e9))

    # -- lockstep participants (sim-time mode) -------------------------------------------------
    def _on_progress(self, msg):
        try:
            self.participants.report(msg.frame_id, stamp_to_ns(msg.stamp),
                                     self._t_ns() if self.started else 0, self.started)
        except ProgressRefused as e:
            if self._refused_progress_warn.ready():
                self.get_logger().warn(f'recorder_progress refused: {e} '
                                       f'({self.participants.refused} refused so far)')
            return
        if not self.started or self.done:
            return   # the start condition is checked by _lockstep_watch
        if self._deferred is not None:
            self._advance()
        elif self.finished:
            self._check_finished()

    def _participants_hold(self, t_ns):
        """Every participant holds the instant ``t_ns``; else the advance waits (from now:
        ``self._deferred``), checked by ``_lockstep_watch`` against the stall limit."""
        if not self.participants.behind(t_ns - self._period_ns() // 2):
            return True
        if self._deferred is None:
            self._deferred = time.monotonic()
            self._next_stall_warn = self._deferred + 1.0
        return False

    def _watch_stall(self, what, t_ns):
        """A WARN every second while stalled by the participants; after the stall limit the
        run stops with an ERROR. Returns True once the run was stopped."""
        now = time.monotonic()
        waited = now - self._deferred
        who = self.participants.behind(t_ns) if what == 'step' \
            else self.participants.unmatched() + self._missing_in_graph()
        if waited > self.stall_limit:
            self._abort(f'lockstep participant(s) {who} did not keep up for {waited:.1f} s '
                        f'(sim.recorder_stall_limit) at t={self.plant.t:.3f} s')
            return True
        if now >= self._next_stall_warn:
            self._next_stall_warn += 1.0
            held = {n: (None if v is None or v < 0 else round(v * 1e-9, 3))
                    for n, v in self.participants.progress.items() if n in who}
            self.get_logger().warn(
                f'waiting for lockstep participant(s) {held} (instant held, s) at '
                f't={self.plant.t:.3f} s: stalled {waited:.1f} s of at most '
                f'{self.stall_limit:g} s' + (' before the start' if what == 'start' else ''))
        return False

    def _abort(self, reason):
        self.get_logger().error(f'{reason}: stopping the run, the recording is incomplete')
        self.aborted = reason
        self._end(f'incomplete: {reason}')

    def _end(self, status):
        self.finished = self.done = True
        self._deferred = None
        if self.done_future is not None:
            self.done_future.set_result(status)
        m = Header(frame_id=status)
        m.stamp = ns_to_stamp(self._t_ns())
        self.end_pub.publish(m)
        if self.participants.names:   # they are matched: let them take it before we exit
            from rclpy.duration import Duration
            self.end_pub.wait_for_all_acked(Duration(seconds=1.0))

    def _check_finished(self):
        if self._participants_hold(self._t_ns()):
            self._end('complete')

    def _missing_in_graph(self):
        """Participants with no node of that name publishing on recorder_progress (a report
        under the name of a node that does not exist is not taken for it)."""
        pubs = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.get_publishers_info_by_topic('recorder_progress')]
        return [n for n in self.participants.names if n not in pubs]

    def _participants_matched(self):
        """Start condition: every participant reports matched and is in the graph."""
        if self.participants.matched() and not self._missing_in_graph():
            return True
        if self._deferred is None:
            self._deferred = time.monotonic()
            self._next_stall_warn = self._deferred + 1.0
        return False

    def _readers(self):
        """The matched state and /clock readers (re-offer t_0 when either grew)."""
        return (self.state_pub.get_subscription_count(), self.clock_pub.get_subscription_count())

    def _graph_matched(self):
        """Start condition: every state and /clock subscription in the graph is matched, so
        t_0 is sent once to all of them. A reader that never matches (incompatible QoS) holds
        the start for at most ``sim.lockstep_timeout`` after the other conditions hold."""
        if self.state_pub.get_subscription_count() >= self.count_subscribers(
                self.state_pub.topic_name) and self.clock_pub.get_subscription_count() >= \
                self.count_subscribers('/clock'):
            return True
        if self._graph_wait is None:
            self._graph_wait = time.monotonic()
        return time.monotonic() - self._graph_wait >= self.lockstep_timeout

    def _on_command(self, msg):
        self.commands_received += 1
        if not (math.isfinite(msg.delta_s) and abs(msg.delta_s) <= MECHANICAL_RANGE):
            # Refused: the previous command stays, and the command timeout keeps running.
            self.refused_commands += 1
            if self._refused_warn.ready():
                self.get_logger().error(
                    f'refused delta_s command {msg.delta_s!r} rad (not finite or beyond the '
                    f'mechanical range of {MECHANICAL_RANGE:.4f} rad): holding '
                    f'{self.command:.4f} rad ({self.refused_commands} refused so far)')
        else:
            self.command = msg.delta_s
            self._last_command_wall = time.monotonic()
            if self._timed_out:
                self._timed_out = False
                self.get_logger().info('commands back')
        if self.sim_mode and self.started and not self.finished and self._deferred is None:
            # Only the command for the state just published advances the lockstep.
            if abs(stamp_to_sec(msg.header.stamp) - self.plant.t) < 0.5 * self.plant.dt:
                self._advance()

    def _lockstep_watch(self):
        if self.done:
            return
        if not self.started:
            if self._wait_for == 0 or (
                    self.state_pub.get_subscription_count() >= self._wait_for
                    and self.count_publishers('delta_s_cmd') >= 1
                    and self.clock_pub.get_subscription_count() >= self.clock_readers
                    and self._participants_matched() and self._graph_matched()):
                self.started = True
                self._deferred = None
                self._start_wall = time.monotonic()
                self._publish()
                self._sent_wall = time.monotonic()
                self._offered_to = self._readers()
            elif self._deferred is not None:
                self._watch_stall('start', 0)
            return
        if self._deferred is not None:
            t_ns = self._t_ns() - (0 if self.finished else RECORDER_WINDOW * self._period_ns())
            if self._watch_stall('step', t_ns):
                return
        if self.finished:
            self._check_finished()
            return
        if self._deferred is not None:
            self._advance()   # still waiting for a participant
            return
        # Before the first answer, offer t_0 again at once when a state or /clock reader
        # matched since it was sent (it has not got t_0: the publishers are volatile); the
        # readers matched before have it (reliable, history 100), and a re-send would be a
        # second sample of t_0 in their recordings. A slow first answer (a loaded machine) is
        # no reason to re-send: that waits the lockstep timeout, as at every other instant.
        if not self.commands_received:
            now = self._readers()
            grew = any(n > o for n, o in zip(now, self._offered_to))
            # A reader that left lowers the mark, so one that takes its place is offered t_0.
            self._offered_to = now if grew else tuple(map(min, now, self._offered_to))
            if grew:
                self._sent_wall = time.monotonic()
                self._publish()
                return
        if time.monotonic() - self._sent_wall < self.lockstep_timeout:
            self._timed_out_once = False
            return
        if not self._timed_out_once:
            # The executor takes the ready timers before the ready subscriptions: after a
            # stall of the process the answer may be waiting behind this timer. Look again on
            # the next tick, after it had its turn, before taking it for a lost answer.
            self._timed_out_once = True
            return
        self._timed_out_once = False
        if self._resends < 3 or self.commands_received == 0:
            # Before the first answer the loop is not up: keep offering t_0, never step.
            self._resends += 1
            self._sent_wall = time.monotonic()
            self._publish()   # a subscriber may not have been matched yet
        else:
            self.get_logger().warn(f'no command for t={self.plant.t:.3f} s: stepping with '
                                   f'delta_s={self.command:.4f} held', throttle_duration_sec=5.0)
            self._advance()

    def _wall_step(self):
        if (self.command_timeout > 0.0 and not self._timed_out
                and time.monotonic() - self._last_command_wall > self.command_timeout):
            self._timed_out = True
            self.command = self.failsafe_command
            if self.commands_received:
                self.get_logger().error(f'no command for {self.command_timeout} s: applying '
                                        f'delta_s = {self.failsafe_command} rad')
            else:   # start-up: the controller may still be starting, not a fault yet
                self.get_logger().info(f'no command yet: applying delta_s = '
                                       f'{self.failsafe_command} rad until the first one')
        self.plant.step(self.command)
        self._step_count += 1
        if self._step_count % self.substeps == 0:
            self._publish()


def main(args=None):
    seen = []

    def done(node):
        seen[:] = [node]
        return node.done

    run_node(PlantSimNode, 'plant_sim', args, done=done)
    if seen and getattr(seen[0], 'aborted', None):
        sys.exit(1)   # the run was stopped (its ERROR line says why)


if __name__ == '__main__':
    main()

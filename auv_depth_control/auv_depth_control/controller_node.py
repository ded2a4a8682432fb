"""depth_controller: the dual-loop depth autopilot as a ROS 2 node.

Subscribes ``state`` (DepthPlaneState) and ``depth_setpoint`` (DepthSetpoint); publishes
``delta_s_cmd`` (SternPlaneCommand), ``controller_state`` (ControllerState) and
``/diagnostics``. All logic is in ``Autopilot`` (no ROS); this node only translates.

``trigger: timer`` runs the loop on a timer at ``rate_hz`` (real vehicles, wall-clock
simulation). ``trigger: event`` runs one step on each accepted state sample with the latest
setpoint (lowest state-to-command latency; the loop then runs at the state rate, which must
match ``rate_hz``, the period the controller is discretized for). ``trigger: state`` runs one
step per state sample once the setpoint of the same stamp is in (simulation-time lockstep:
deterministic). In all modes a wall-clock watchdog publishes the failsafe command when the data
goes stale, and control resumes by itself.

One source per input, judged by what the publishers send (``sources.SourceProbe``: the
DDS publication sequence numbers tell writers apart; a writer is live while it sent within
``sources.SOURCE_WINDOW``, 1 s). ``state``: the incumbent wins, the writer live for longest
is used and every sample of another is dropped from its message info before decoding
(``sources.SourceTracker``: doubtful samples near a crossing of the writers' numbers are
refused too), counted, and /diagnostics reports ERROR naming the topic and the count while
the loop goes on. ``depth_setpoint``: while it has more than one live publisher, every
setpoint is refused, so the watchdog commands the failsafe (ERROR as above).
A dead endpoint still in the graph (a process killed with SIGKILL stays there about 20 s)
blocks nothing: a restarted plant is used as soon as the dead one's window has passed. The
graph's count is only reported (``graph_publishers`` in /diagnostics).

Actuator awareness (``actuator_monitor.*``, ``limit_cycle.*``; auv_depth_control/
actuator_monitor.py, the same ``ActuatorSupervisor`` that ``simulate`` runs): the measured
stern-plane angle arrives as sensor_msgs/JointState on ``actuator_monitor.feedback_topic``
(joint ``actuator_monitor.joint_name``); when present, the inner PID's anti-windup works on
the real angle and the fin is checked against its configuration; without it the limit-cycle
detector watches the loop's own signals. Findings are reported in /diagnostics (status
'<node>: actuator', WARN then ERROR) and answered by de-rating the loop (bumpless, through
the controller's reconfiguration). In lockstep, once fin feedback has been seen, a state is
answered when the reading of its stamp is in (at most max(``actuator_monitor.
feedback_timeout``, 2 s) wall later), so the run stays deterministic.

ControllerState carries NaN only in the fields of a part that is off (the reference model's
``reference_*``, the observer's ``*_estimate``: NaN = not computed). Every other field is
defined: one without a value yet (before the first state or setpoint, while states are
refused) is 0.0, and ``failsafe_active`` with its ``failsafe_reason`` ('no state received',
'no setpoint received', 'state older than ...') says the numbers are not a control step's;
``speed`` is the U the loops use (``feedforward.speed`` when not scheduled).

Managed node (rclpy.lifecycle, the states of ROS 2 managed nodes):

- ``unconfigured``: parameters declared (``ros2 param`` works), nothing subscribed, no
  command; /diagnostics WARN "unconfigured".
- ``configure`` -> ``inactive``: the parameters are checked and the control law built; the
  subscriptions are live and the loop runs DISARMED: it publishes the neutral command
  (``failsafe.delta_s``, reached within the rate limit) and its controller_state
  (failsafe_reason "disarmed"); /diagnostics OK "inactive (disarmed)".
- ``activate`` -> ``active``: armed, closed loop. Until the first state and setpoint arrive
  the command is the failsafe and /diagnostics says WARN "armed, waiting for ..." (an INFO
  line in the log, no ERROR) for ``first_input_timeout`` s; after that, or when data that had
  come goes stale, ERROR as before.
- ``deactivate`` -> ``inactive``: back to the neutral command within the rate limit; the
  loops are held at the command in force, so re-activation is bumpless.
- ``cleanup`` -> ``unconfigured`` (subscriptions, publishers, timers and the source probe
  destroyed; the actuator monitor's findings and de-rating go with the control law);
  ``shutdown`` -> ``finalized``.

``autostart`` (default true, as the nav2 lifecycle manager's ``autostart``) configures and
activates in the constructor: ``ros2 run``, ``compose`` and the tests stay one step. With
``autostart: false`` the node waits unconfigured for ``ros2 lifecycle set /depth_controller
configure`` and ``... activate`` (a vehicle armed by its mission manager).
"""

import math
from operator import attrgetter
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import QoSPolicyKind, QoSProfile
from sensor_msgs.msg import JointState

from auv_depth_control.actuator_monitor import ActuatorSupervisor
from auv_depth_control.autopilot import Autopilot, ERROR, OK, WARN
from auv_depth_control.cdr import decoder, fast_callback
from auv_depth_control.cdr_encode import fast_publish
from auv_depth_control.exceptions import ConfigError, StartupError
from auv_depth_control.lockstep import LockstepPairing
from auv_depth_control.parameters.activity import inactive_parameters
from auv_depth_control.parameters.controller import (
    controller_from_params,
    monitor_from_params,
    NODE_PARAMS,
)
from auv_depth_control.parameters.ros import ParameterSet
from auv_depth_control.runtime import (
    CONTROL_QOS,
    incompatible_qos_message,
    ns_to_stamp,
    Periodic,
    run_node,
    setpoint_durability,
    stamp_to_ns,
    stamp_to_sec,
    Throttle,
)
from auv_depth_control.sources import SourceProbe
from auv_interfaces.msg import (
    ControllerState,
    DepthPlaneState,
    DepthSetpoint,
    SternPlaneCommand,
)

# Lockstep: wall seconds a state waits at least for the fin reading of its stamp (published
# just before it by the plant) before it is answered without one (a loaded machine delays it).
LOCKSTEP_FIN_WAIT = 2.0
_LEVEL = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


class DepthControllerNode(LifecycleNode):
    PARAMS = NODE_PARAMS   # run_node checks the parameter files against these first
    BUILD = staticmethod(controller_from_params)

    def __init__(self, **kwargs):
        super().__init__('depth_controller', **kwargs)
        self.params = ParameterSet(self, NODE_PARAMS, self._build, self._apply)
        p = self.params.values
        self.dt = 1.0 / p['rate_hz']
        self.lockstep = p['trigger'] == 'state'
        self.event = p['trigger'] == 'event'
        self.frame_id = p['frame_id']
        self.hardware_id = p['diagnostics.hardware_id']
        self.first_input_timeout = p['first_input_timeout']
        self.autopilot = None   # built at configure
        self.supervisor = None   # the actuator monitor around it, built with it
        self.source_probe = None   # live publishers of the inputs (configured node only)
        self._inactive = None   # the inactive parameters last warned about
        self.armed = False
        self.lifecycle_state = 'unconfigured'
        self.status = None
        self.steps = 0
        self._entities = []   # publishers, subscriptions, timers of the configured node
        self._sp_sub = None
        self.sources = {'state': 0, 'depth_setpoint': 0}   # graph publishers on each input
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self.add_on_set_parameters_callback(self._refuse_clock_change)
        # /diagnostics from construction on: it says the lifecycle state in every state.
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag = Periodic(p['diagnostics_period'], self._publish_diagnostics)
        self.create_timer(self._diag.period, self._diag.from_timer, clock=steady)
        self.periodic = (self._diag,)
        if p['autostart']:
            for name, trigger in (('configure', self.trigger_configure),
                                  ('activate', self.trigger_activate)):
                if trigger() != TransitionCallbackReturn.SUCCESS:
                    raise StartupError(f'autostart: {name} failed: {self._failure}')

    # -- lifecycle -------------------------------------------------------------------------
    def _transition(self, name, fn):
        """Run a transition body; a refusal or an exception is logged with its reason
        (rclpy's lifecycle turns an exception into ERROR silently)."""
        self._failure = ''
        try:
            fn()
        except (ConfigError, StartupError) as e:
            self._failure = str(e)
        except Exception as e:   # noqa: BLE001 - reported, and the transition fails
            self._failure = f'{type(e).__name__}: {e}'
        if self._failure:
            self.get_logger().error(f'{name} failed: {self._failure}')
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state):
        return self._transition('configure', self._configure)

    def on_activate(self, state):
        return self._transition('activate', self._activate)

    def on_deactivate(self, state):
        return self._transition('deactivate', self._deactivate)

    def on_cleanup(self, state):
        return self._transition('cleanup', self._cleanup)

    def on_shutdown(self, state):
        return self._transition('shutdown', self._cleanup)

    def _configure(self):
        # Parameters checked as a whole (they may have been set while unconfigured).
        cfg, settings = controller_from_params(dict(self.params.values))
        p = self.params.values
        self.autopilot = Autopilot(cfg, settings, self.dt)
        self.supervisor = ActuatorSupervisor(monitor_from_params(p), self.autopilot)
        self._fin_joint = p['actuator_monitor.joint_name']
        self._fin_topic = self.resolve_topic_name(p['actuator_monitor.feedback_topic'])
        self._fin_timeout = p['actuator_monitor.feedback_timeout']
        self._fin = {}              # stamp (ns) -> measured stern-plane angle (rad)
        self._fin_latest = None     # (stamp s, angle rad) of the newest reading
        self.fin_rejected = 0
        self.fin_missing = 0        # control steps without a reading once there were some
        self._fin_waiting = None    # lockstep: (state stamp ns, stamp, steady t) waiting
        self.status = None
        self.steps = 0
        self.pairing = LockstepPairing()
        self._last_cmd_stamp = None   # ns
        self._last_cmd = None
        self._last_cmd_mono = None   # steady time of the last command sent
        self._armed_mono = None   # steady time of the activation
        self._was_waiting = False   # the last step was the armed wait for the first inputs
        self._state_warn, self._sp_warn = Throttle(2.0), Throttle(2.0)
        self._several_warn = Throttle(2.0)
        log = self.get_logger()
        self.cmd_pub = self.create_publisher(
            SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS,
            event_callbacks=PublisherEventCallbacks(incompatible_qos=lambda e: log.error(
                incompatible_qos_message(self.resolve_topic_name('delta_s_cmd'), e, 'sub'))))
        self.state_pub = self.create_publisher(ControllerState, 'controller_state', CONTROL_QOS)
        # Per step: one message of each, refilled (publish() serializes it at once).
        self._cmd_msg, self._cs_msg = SternPlaneCommand(), ControllerState()
        self._cmd_msg.header.frame_id = self._cs_msg.header.frame_id = self.frame_id
        self._cs_every = p['controller_state_decimation']
        self._cs_check = {}   # _state_msg: (reference, observer enabled) -> fields to check
        # Per step, as CDR bytes packed by cdr_encode (no conversion of the message to C).
        self._send_cmd, self._send_cs = fast_publish(self.cmd_pub), fast_publish(self.state_pub)
        ents = [self.cmd_pub, self.state_pub]
        # Before the state's: an executor that takes ready callbacks in creation order then
        # has the fin reading (published just before the state) when the state comes.
        # Raw subscriptions decoded by cdr.py (rclpy's conversion of each sample to Python
        # was the largest cost of a lockstep step after the control law): fast_callback.
        cb, raw = fast_callback(JointState, self._on_joint_state)
        ents.append(self.create_subscription(JointState, p['actuator_monitor.feedback_topic'],
                                             cb, CONTROL_QOS, raw=raw))
        # Live publishers of the inputs, from the message info of these subscriptions.
        self.source_probe = SourceProbe(('state', 'depth_setpoint'), self._sources_changed)
        name = self.resolve_topic_name('state')
        # Only the in-use writer's samples are decoded (sources.SourceTracker: the writer live
        # for longest); another's are dropped from the message info and counted.
        self.rogue_state = 0
        self._rogue_warn = Throttle(2.0)
        cb, raw = self._state_callback()
        ents.append(self.create_subscription(
            DepthPlaneState, 'state', self.source_probe.callback(
                'state', cb, exclusive=True, refused=self._rogue_sample), CONTROL_QOS,
            raw=raw, event_callbacks=(
                SubscriptionEventCallbacks(incompatible_qos=lambda e: log.error(
                    incompatible_qos_message(name, e, 'pub'))))))
        self._sp_sub = None
        self._sp_retired = []   # replaced setpoint subscriptions, destroyed at the next check
        self._subscribe_setpoint()
        # The setpoint's writers are counted on a VOLATILE subscription of their own: the
        # latched history a TRANSIENT_LOCAL one receives would look like a second writer.
        ents.append(self.source_probe.watch(self, 'depth_setpoint', DepthSetpoint,
                                            CONTROL_QOS))
        # Each periodic task runs on its timer and, when the executor is late with it (an
        # input flood), from the input callbacks (runtime.Periodic).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep or self.event:
            loop = Periodic(min(0.05, settings.watchdog_timeout / 4.0), self._watchdog)
            ents.append(self.create_timer(loop.period, loop.from_timer, clock=steady))
        else:   # on the node's clock, as the timer (simulation time when use_sim_time)
            loop = Periodic(self.dt, self._on_timer,
                            clock=lambda: self.get_clock().now().nanoseconds * 1e-9)
            ents.append(self.create_timer(self.dt, loop.from_timer))
        graph = Periodic(0.25, self._check_sources)
        ents.append(self.create_timer(graph.period, graph.from_timer, clock=steady))
        self.periodic = (loop, self._diag, graph)
        self.sources = {'state': 0, 'depth_setpoint': 0}
        self._entities = ents + self._entities
        self.lifecycle_state = 'inactive'
        log.info(f'configured: mode {cfg.mode}, {p["rate_hz"]} Hz, trigger {p["trigger"]}; '
                 'inactive (disarmed): neutral command')
        self._warn_inactive()   # parameters that do nothing in this configuration

    def _activate(self):
        self.armed = True
        self._armed_mono = time.monotonic()
        self.lifecycle_state = 'active'
        self.get_logger().info('active: armed, closed loop')

    def _deactivate(self):
        self.armed = False
        self.lifecycle_state = 'inactive'
        self.get_logger().info('inactive: disarmed, going to the neutral command '
                               f'{self.autopilot.settings.failsafe_delta_s} rad')

    def _cleanup(self):
        self.armed = False
        for e in self._entities:
            kind = type(e).__name__
            if kind == 'Timer':
                self.destroy_timer(e)
            elif kind == 'Subscription':
                self.destroy_subscription(e)
            else:
                self.destroy_publisher(e)
        self._entities = []
        self._sp_sub = None
        self._sp_retired = []
        self.source_probe = None
        self.periodic = (self._diag,)
        self.autopilot = None
        self.supervisor = None
        self.status = None
        self._inactive = None   # the next configuration says its inactive parameters again
        self.lifecycle_state = 'unconfigured'

    def _refuse_clock_change(self, params):
        self._poll()   # a parameter storm must not starve the loop either
        # A clock change at run time would stop a timer-driven loop (no /clock yet) while
        # the last status still says ok: the clock is chosen at start.
        for p in params:
            if p.name == 'use_sim_time' and bool(p.value) != self._use_sim_time:
                return SetParametersResult(
                    successful=False, reason='use_sim_time: set it at start (--ros-args -p '
                    'use_sim_time:=true), not at run time')
        return SetParametersResult(successful=True)

    def _build(self, values):
        """The whole change checked, then against the command in force (a rate limit holds
        through any change: ``Autopilot.check_reconfigure``; unconfigured, there is none)."""
        built = controller_from_params(values)
        if getattr(self, 'autopilot', None) is not None:
            self.autopilot.check_reconfigure(built[0])
        return built

    def _apply(self, built):
        cfg, settings = built
        if self.autopilot is None:
            return   # unconfigured: configure builds from the values in force
        self.autopilot.reconfigure(cfg, settings)
        # The de-rating in force stays applied on the new parameters.
        self.supervisor.set_base(cfg, monitor_from_params(self.params.values))
        self._fin_joint = self.params.values['actuator_monitor.joint_name']
        self._fin_timeout = self.params.values['actuator_monitor.feedback_timeout']
        self.get_logger().info(f'parameters updated (mode {cfg.mode})')
        self._warn_inactive()

    def _warn_inactive(self):
        """Warn (once per distinct set) about parameters that do nothing in this
        configuration (parameters.activity): accepted, but inactive."""
        off = inactive_parameters(self.params.values)
        if off and off != self._inactive:
            # WARN for what was set away from its default and does nothing (a setting the
            # user believes in force); the ones left at their defaults are normal (the fuzzy
            # sets in pid mode ...): one INFO line that says how to list them.
            default = {spec.name: spec.default for spec in NODE_PARAMS}
            changed = {k: r for k, r in off.items()
                       if self.params.values.get(k) != default.get(k)}
            if changed:
                self.get_logger().warn('set but inactive in this configuration: ' + '; '.join(
                    f'{k} ({r})' for k, r in sorted(changed.items())))
            if len(off) > len(changed):
                self.get_logger().info(
                    f'{len(off) - len(changed)} parameters at their defaults are inactive in '
                    'this configuration (docs/parameters_activity.md)')
        self._inactive = off

    # -- inputs ----------------------------------------------------------------------------
    def _subscribe_setpoint(self):
        """(Re)subscribe ``depth_setpoint`` with the durability its publishers offer: a
        latched (TRANSIENT_LOCAL) setpoint is received again after a restart, and a VOLATILE
        publisher (``ros2 topic pub``) still matches."""
        for old in self._sp_retired:   # replaced at an earlier check: no wait set holds it now
            self._entities.remove(old)
            self.destroy_subscription(old)
        self._sp_retired = []
        want = setpoint_durability(self.get_publishers_info_by_topic(
            self.resolve_topic_name('depth_setpoint')))
        if self._sp_sub is not None:
            if self._sp_durability == want:
                return
            # Retired, not destroyed: this runs in a callback of the executor, which may hold
            # the subscription's QoS event in the wait set it is working through (destroyed,
            # rclpy raises InvalidHandle from spin_once). Its messages are ignored from now on.
            self._sp_retired.append(self._sp_sub)
            self.get_logger().info(f'depth_setpoint: a publisher offers {want.name.lower()} '
                                   'durability: subscribed again to match it')
        self._sp_durability = want
        qos = QoSProfile(depth=CONTROL_QOS.depth, reliability=CONTROL_QOS.reliability,
                         history=CONTROL_QOS.history, durability=want)
        name = self.resolve_topic_name('depth_setpoint')

        def incompatible(e):
            if e.last_policy_kind != QoSPolicyKind.DURABILITY:   # that one: subscribe again
                self.get_logger().error(incompatible_qos_message(name, e, 'pub'))

        token = self._sp_token = object()

        def on_setpoint(msg):
            if token is self._sp_token:   # the current subscription, not a retired one
                self._on_setpoint(msg)

        cb, raw = fast_callback(DepthSetpoint, on_setpoint)
        self._sp_sub = self.create_subscription(
            DepthSetpoint, 'depth_setpoint', cb, qos, raw=raw,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible))
        self._entities.append(self._sp_sub)

    def _check_sources(self):
        self._subscribe_setpoint()
        self.source_probe.check_expired()   # a writer gone silent: reported
        for topic in self.sources:   # reported only: a dead endpoint stays ~20 s in the graph
            self.sources[topic] = self.count_publishers(topic)

    def _rogue_sample(self):
        """A state sample of a writer other than the one in use: dropped undecoded."""
        self.rogue_state += 1
        self._poll()   # a flood must not starve the timers' tasks either

    def _sources_changed(self, topic, n):
        """The count of live publishers on ``topic`` changed (logged at most every 2 s while
        a flood makes it flicker; the first change always)."""
        probe = self.source_probe
        if n > 1:
            if not self._several_warn.ready():
                return
            if topic == 'state':
                self.get_logger().error(
                    f'{n} live publishers on state: using the one live for longest, refusing '
                    f'samples of the others ({self.rogue_state} so far)')
            else:
                self.get_logger().error(f'{n} live publishers on {topic}: refusing every '
                                        'sample until one is left')
        elif n == 1 and probe is not None and probe.trackers[topic].writers_seen > 1:
            self.get_logger().info(f'one live publisher on {topic}')

    def live_sources(self, topic):
        """Live publishers of ``topic``; the graph's count where the rmw gives no sequence
        numbers (or the node is not configured: no probe)."""
        probe = self.source_probe
        if probe is None or probe.trackers[topic].unsupported:
            return self.sources[topic]
        return probe.live(topic)

    def _several(self, topic):
        n = self.live_sources(topic)
        if n < 2:
            return ''
        if topic == 'state':
            return (f'{n} live publishers on state (one source expected): using the one live '
                    f'for longest, {self.rogue_state} samples of the others refused')
        return f'{n} live publishers on {topic} (one source expected)'


    def _poll(self):
        for task in self.periodic:
            task.poll()

    def _state_callback(self):
        """``(callback, raw)`` of the state subscription. Raw (cdr.py): the same bytes as the
        last accepted sample (a runaway writer repeating itself) are refused before decoding,
        as the autopilot would refuse them (a stamp not newer), except in simulation time and
        in lockstep (a re-sent state is answered) and when the wall clock went back (the
        autopilot's time-jump rule decides then); bytes that are no message are counted."""
        self._raw = self._last_state_raw = None
        self._last_state_wall = -math.inf
        cb, raw = fast_callback(DepthPlaneState, self._on_state)
        if not raw:
            return cb, raw
        dec = decoder(DepthPlaneState)
        check = not (self.lockstep or self._use_sim_time)

        def on_bytes(data):
            if check and data == self._last_state_raw and (
                    time.time() >= self._last_state_wall
                    - max(self.autopilot.settings.state_time_jump, 0.0)):
                self.autopilot.rejected_state += 1
                self._poll()
                if self._state_warn.ready():
                    self.get_logger().warn('state rejected: the same sample again (duplicate)')
                return
            msg = dec(data)
            if msg is None:
                self.autopilot.rejected_state += 1
                self._poll()
                if self._state_warn.ready():
                    self.get_logger().warn('state rejected: bytes that are not a '
                                           'DepthPlaneState')
                return
            self._raw = data
            self._on_state(msg)
            self._raw = None
        return on_bytes, True

    def _on_state(self, msg):
        self._poll()
        stamp = stamp_to_sec(msg.header.stamp)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.lockstep and stamp_ns == self._last_cmd_stamp and self._last_cmd is not None:
            self._send_cmd(self._last_cmd)   # the plant re-sent: answer the same
            return
        if self.lockstep and self.pairing.is_pending(stamp_ns):
            return   # re-sent while we wait for its setpoint
        clock = self.get_clock().now().nanoseconds * 1e-9
        age = None if self.lockstep else clock - stamp
        jumps = self.autopilot.time_jumps
        reason = self.autopilot.on_state(stamp, msg.depth, msg.depth_rate, msg.pitch,
                                         msg.pitch_rate, time.monotonic(), age,
                                         msg.speed if msg.has_speed else None, clock)
        if reason:
            if self._state_warn.ready():
                self.get_logger().warn(f'state rejected: {reason}')
            return
        self._last_state_raw, self._last_state_wall = self._raw, clock
        if self.autopilot.time_jumps != jumps:
            self.get_logger().warn(f'time went back to {stamp:.3f} s (restarted simulation or '
                                   'clock reset): loops re-initialised, control goes on')
            if self.lockstep:
                self.pairing.restart(stamp_ns)
                self._last_cmd_stamp = None
        if self.lockstep:
            self._answer(self.pairing.offer_state(stamp_ns), msg.header.stamp)
        elif self.event:
            self._control(self.get_clock().now().to_msg())

    def _on_setpoint(self, msg):
        self._poll()
        if (reason := self._several('depth_setpoint')):
            self.autopilot.rejected_setpoint += 1
            if self._sp_warn.ready():
                self.get_logger().warn(f'setpoint refused: {reason}')
            return
        reason = self.autopilot.on_setpoint(msg.depth, msg.depth_rate if msg.has_depth_rate
                                            else None, time.monotonic())
        if reason:
            if self._sp_warn.ready():
                self.get_logger().warn(f'setpoint refused: {reason}')
            return
        if self.lockstep:
            self._answer(self.pairing.offer_setpoint(stamp_to_ns(msg.header.stamp)))

    def _on_joint_state(self, msg):
        """Fin feedback: the measured stern-plane angle (bad readings are counted, never
        used)."""
        try:
            pos = float(msg.position[list(msg.name).index(self._fin_joint)])
        except (ValueError, IndexError):
            return   # another joint's states, or no position for ours
        if not (math.isfinite(pos) and abs(pos) <= math.pi / 2):
            self.fin_rejected += 1
            return
        ns = stamp_to_ns(msg.header.stamp)
        self._fin[ns] = pos
        if len(self._fin) > 64:
            del self._fin[min(self._fin)]
        self._fin_latest = (ns * 1e-9, pos)
        w = self._fin_waiting
        if w is not None and ns >= w[0]:
            self._fin_waiting = None
            self._answer(w[0], w[1], fin_checked=True)

    def _fin_position(self):
        """The measured angle for the state being answered: in lockstep the reading of its
        stamp; otherwise the newest, if stamped within feedback_timeout of the state."""
        st = self.autopilot.state
        if st is None or not self.supervisor.enabled or not self.supervisor.config.feedback:
            return None
        if self.lockstep:
            return self._fin.get(int(round(st.stamp * 1e9)))
        f = self._fin_latest
        return f[1] if f is not None and abs(st.stamp - f[0]) <= self._fin_timeout else None

    def _answer(self, stamp_ns, stamp=None, fin_checked=False):
        """Lockstep: control for the state stamped ``stamp_ns`` once the pairing allows
        (and, once fin feedback has been seen, its reading is in)."""
        if stamp_ns is None:
            return
        if (not fin_checked and self.supervisor.enabled and self.supervisor.config.feedback
                and stamp_ns not in self._fin and (self._fin or self.count_publishers(
                    self._fin_topic) > 0)):
            self._fin_waiting = (stamp_ns, stamp, time.monotonic())
            return
        # The plant is blocked waiting for this answer: its state is current by construction.
        self.autopilot.refresh_state_arrival(time.monotonic())
        self._control(stamp if stamp is not None else ns_to_stamp(stamp_ns))

    # -- output ----------------------------------------------------------------------------
    def _on_timer(self):
        self._control(self.get_clock().now().to_msg())

    def _watchdog(self):
        # Lockstep: until both inputs have arrived once, the loop is not up yet: a command
        # stamped with the initial sim time would be taken for the answer to the first state
        # and make the run depend on discovery timing. After that, stale data -> failsafe.
        # In lockstep a state that stopped coming means the plant, which owns the time, has
        # finished or died: nobody waits for a command, none is sent (a finished run ends
        # cleanly; /diagnostics reports ERROR 'no command sent'). A setpoint that goes stale
        # while the plant waits is answered with the failsafe.
        a = self.autopilot
        now = time.monotonic()
        w = self._fin_waiting
        if w is not None and now - w[2] > max(self._fin_timeout, LOCKSTEP_FIN_WAIT):
            self._fin_waiting = None   # the fin reading did not come: answer without it
            self._answer(w[0], w[1], fin_checked=True)
        if self.event and a.stale_reason(now):
            self._control(self.get_clock().now().to_msg())
        elif a.has_state and a.has_setpoint and a.stale_reason(now) and not (
                self.lockstep and a.state_age(now) > a.settings.watchdog_timeout):
            self._control(self.get_clock().now().to_msg())

    def _waiting(self):
        """Armed but the first state or setpoint has not come yet (within
        ``first_input_timeout``): the failsafe command is expected, not a fault."""
        a = self.autopilot
        if a.has_state and a.has_setpoint:
            return ''
        since = time.monotonic() - self._armed_mono
        if self.first_input_timeout > 0.0 and since > self.first_input_timeout:
            return ''
        missing = ' and '.join(n for n, ok in (('state', a.has_state),
                                                ('setpoint', a.has_setpoint)) if not ok)
        return f'armed, waiting for the first {missing} ({since:.1f} s)'

    def _control(self, stamp):
        if not self.armed:
            r = self.autopilot.disarmed_step()   # neutral command; no actuator monitoring
        else:
            fin = self._fin_position()
            if fin is None and self.supervisor.feedback_samples:
                self.fin_missing += 1
            r = self.autopilot.step(time.monotonic(), delta_bounds=self.supervisor.bounds(fin))
            st = self.autopilot.state
            if st is not None:
                old = self.supervisor.status
                new = self.supervisor.after_step(st.stamp, r, fin)
                if new.level != old.level or new.kind != old.kind:
                    line = (f'actuator: {new.reason} (de-rating: '
                            f'{self.supervisor.applied.describe()})')
                    log = self.get_logger()
                    if new.level == ERROR:   # one call site per severity (rclpy's rule)
                        log.error(line)
                    elif new.level == WARN:
                        log.warn(line)
                    else:
                        log.info(line)
        self.steps += 1
        waiting = r.status == ERROR and self._waiting()
        was_error = self.status is not None and self.status.status == ERROR \
            and not self._was_waiting
        if waiting:
            if not self._was_waiting:
                self.get_logger().info(f'{waiting}: commanding delta_s = {r.delta_s:.4f} rad')
        elif r.status == ERROR and not was_error:
            self.get_logger().error(f'failsafe: {r.failsafe}; commanding delta_s = '
                                    f'{r.delta_s:.4f} rad')
        elif r.status != ERROR and self._was_waiting and self.armed:
            self.get_logger().info('first state and setpoint in: closed loop')
        elif r.status != ERROR and was_error and self.armed:
            self.get_logger().info('data back: control resumed')
        self._was_waiting = bool(waiting)
        self.status = r
        cmd = self._cmd_msg
        cmd.header.stamp = stamp
        cmd.delta_s = r.delta_s
        self._send_cmd(cmd)
        self._last_cmd_mono = time.monotonic()
        self._last_cmd_stamp, self._last_cmd = stamp_to_ns(stamp), cmd
        if (self.steps - 1) % self._cs_every == 0:   # the first step, then every N-th
            self._send_cs(self._state_msg(stamp, r))

    def _state_msg(self, stamp, r):
        o, a = r.loop, self.autopilot
        m = self._cs_msg
        m.header.stamp = stamp
        m.mode = a.ctrl.mode
        m.depth_setpoint, m.depth = float(r.depth_setpoint), float(r.depth)
        m.depth_error, m.depth_error_rate = o.depth_error, o.depth_error_rate
        m.fuzzy_output, m.lead_output = o.fuzzy_output, o.lead_output
        m.feedforward_pitch = o.feedforward_pitch
        # Both errors reference minus measured (the loop's own pitch_error is the opposite).
        m.pitch_reference, m.pitch_error = o.pitch_reference, -o.pitch_error
        m.delta_s_unlimited, m.delta_s = o.delta_s_unlimited, r.delta_s
        m.pitch_reference_saturated = o.pitch_reference_saturated
        m.delta_s_saturated = o.delta_s_saturated
        m.delta_s_rate_limited = o.delta_s_rate_limited
        m.failsafe_active = bool(r.failsafe)
        m.failsafe_reason = r.failsafe
        m.rejected_state_samples = a.rejected_state + self.rogue_state   # others' included
        m.rejected_setpoints = a.rejected_setpoint
        m.reference_depth, m.reference_depth_rate = o.reference_depth, o.reference_rate
        m.reference_depth_accel = o.reference_accel
        m.depth_estimate, m.depth_rate_estimate = o.depth_estimate, o.depth_rate_estimate
        m.heave_estimate, m.speed = o.heave_estimate, o.speed
        c = a.ctrl.config
        key = (c.reference.enabled, c.observer.enabled)
        check = self._cs_check.get(key)
        if check is None:   # once per configuration: the fields off, the double fields on
            off = set()   # NaN = this part of the controller is off (documented sentinel)
            if not c.reference.enabled:
                off |= {'reference_depth', 'reference_depth_rate', 'reference_depth_accel'}
            if not c.observer.enabled:
                off |= {'depth_estimate', 'depth_rate_estimate', 'heave_estimate'}
            on = tuple(n for n, kind in m.get_fields_and_field_types().items()
                       if kind == 'double' and n not in off)
            check = self._cs_check[key] = (tuple(off), on, attrgetter(*(f'_{n}' for n in on)))
        off, on, values = check
        if not math.isfinite(m.speed):
            m.speed = c.feedforward_speed   # the U of the unscheduled loops
        if not all(map(math.isfinite, values(m))):   # (the slots the setters filled)
            for name in on:
                if not math.isfinite(getattr(m, name)):
                    setattr(m, name, 0.0)   # no value yet (see the module docstring): never NaN
        for name in off:
            setattr(m, name, math.nan)
        return m

    def _no_speed(self):
        """Speed scheduling is on but the state in use carries no speed (has_speed false)."""
        st = self.autopilot.state
        return bool(self.autopilot.ctrl.config.speed_scheduling and st is not None
                    and st.speed is None)

    def _publish_diagnostics(self):
        a, r = self.autopilot, self.status
        # As diagnostic_updater names a task: node name (no namespace, no slash), ': ', task.
        st = DiagnosticStatus(name=f'{self.get_name()}: depth autopilot',
                              hardware_id=self.hardware_id)
        if a is None:
            st.level = DiagnosticStatus.WARN
            st.message = 'unconfigured: no command published (ros2 lifecycle set ... configure)'
            st.values = [KeyValue(key='lifecycle_state', value=self.lifecycle_state)]
            self._publish_status(st)
            return
        silent = None if self._last_cmd_mono is None else time.monotonic() - self._last_cmd_mono
        several = '; '.join(filter(None, (self._several(t) for t in self.sources)))
        waiting = self.armed and self._waiting()
        if several and 'depth_setpoint' in several:
            st.level, st.message = DiagnosticStatus.ERROR, f'{several}: inputs refused'
        elif r is None and self.armed and waiting:
            st.level, st.message = DiagnosticStatus.WARN, waiting
        elif r is None and not self.armed:
            st.level, st.message = DiagnosticStatus.OK, 'inactive (disarmed): no step yet'
        elif r is None:
            st.level, st.message = DiagnosticStatus.ERROR, 'no control step yet'
        elif silent > a.settings.watchdog_timeout:
            # Judged on the steady clock: a loop that stopped (a timer on a clock that does
            # not run) is an error whatever the last step said.
            st.level = DiagnosticStatus.ERROR
            st.message = f'no command sent for {silent:.2f} s'
        elif not self.armed:
            st.level = DiagnosticStatus.OK
            st.message = f'inactive (disarmed): neutral command delta_s = {r.delta_s:.4f} rad'
        elif waiting and r.status == ERROR:
            st.level, st.message = DiagnosticStatus.WARN, waiting
        else:
            st.level = _LEVEL[r.status]
            if r.status == ERROR:
                st.message = f'stale data: {r.failsafe}'
            elif r.failsafe:
                st.message = r.failsafe
            elif r.status == WARN:
                st.message = 'saturated or setpoint clamped'
            else:
                st.message = 'ok'
            if r.status != ERROR and self._no_speed():
                st.level = max(st.level, DiagnosticStatus.WARN)
                fallback = (f'no speed in the state: scheduling on the fallback '
                            f'feedforward.speed {a.ctrl.config.feedforward_speed} m/s')
                st.message = fallback if st.message == 'ok' else f'{st.message}; {fallback}'
        if several and 'depth_setpoint' not in several:
            # state: the loop goes on with the writer in use; its own status follows
            st.level, st.message = DiagnosticStatus.ERROR, f'{several}; loop: {st.message}'
        st.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('lifecycle_state', self.lifecycle_state),
            ('mode', a.ctrl.mode), ('steps', self.steps),
            ('rejected_state_samples', a.rejected_state + self.rogue_state),
            ('rejected_setpoints', a.rejected_setpoint),
            ('clamped_setpoints', a.clamped_setpoint), ('stale_events', a.stale_events),
            ('time_jumps', a.time_jumps),
            ('speed', 'none (fallback)' if self._no_speed() else
             (a.state.speed if a.state is not None else 'n/a')),
            ('graph_publishers', ', '.join(f'{t} {n}' for t, n in self.sources.items())),
            ('live_publishers', ', '.join(f'{t} {self.live_sources(t)}' for t in self.sources)),
            ('refused_other_writer_states', self.rogue_state),
            ('delta_s', r.delta_s if r else 'n/a'))]
        self._publish_status(st, self._actuator_status())

    def _publish_status(self, *statuses):
        arr = DiagnosticArray(status=list(statuses))
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def _actuator_status(self):
        """The actuator monitor's finding as its own diagnostic task."""
        sup = self.supervisor
        f = sup.status
        st = DiagnosticStatus(name=f'{self.get_name()}: actuator',
                              hardware_id=self.hardware_id, level=_LEVEL[f.level],
                              message=f.reason if sup.enabled else 'monitor disabled')
        fin = self._fin_position()
        st.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('fin_feedback', 'present' if fin is not None else 'absent'),
            ('fin_measured', fin if fin is not None else 'n/a'),
            ('finding', f.kind or 'none'), ('estimate', f.estimate),
            ('since', f.since), ('derating', sup.applied.describe()),
            ('delta_rate_limit', self.autopilot.ctrl.config.delta_rate_limit),
            ('delta_limit', self.autopilot.ctrl.config.delta_limit),
            ('limit_cycle_level', sup.lc.level), ('reconfigurations', sup.reconfigurations),
            ('fin_rejected', self.fin_rejected), ('fin_missing', self.fin_missing))]
        return st


def main(args=None):
    run_node(DepthControllerNode, 'depth_controller', args)


if __name__ == '__main__':
    main()

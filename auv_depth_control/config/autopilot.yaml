# The controller side with the schema defaults: depth_controller, setpoint and
# nav_adapter, the configuration a vehicle starts from (share/auv_depth_control/config).
# Every gain, limit, rate, membership function and rule is here. The simulator's
# parameters are in auv_plant_sim/config/plant_sim.yaml; the paper's configuration is
# auv_plant_sim/config/paper.yaml.
# Generated from the node schemas by tools/generate_params.py: edit the schemas, not this
# file (a test fails when they drift apart). Units: SI and radians; depth positive down; pitch
# positive nose up (marine convention, see docs/design.md "Conventions").

# ---- depth controller (auv_depth_control) ----
/**/depth_controller:
  ros__parameters:
    # outer loop: fuzzy_lead | fuzzy | pid
    mode: pid
    # control rate, Hz
    rate_hz: 50.0
    # limit on the pitch reference, rad
    pitch_limit: 0.31
    # limit on |delta_s|, rad
    delta_limit: 0.4
    # limit on the delta_s rate, rad/s (0 = off; else at least 0.01: a smaller one freezes the
    # command)
    delta_rate_limit: 0.5
    # decay time of the bumpless-transfer offset, s
    bumpless_time: 2.0
    # scaling of the depth error into the e universe, 1/m (> 0)
    fuzzy.e_gain: 4.52
    # scaling of the error rate into the de universe, s/m (> 0)
    fuzzy.de_gain: 6.78
    # scaling of the fuzzy output, rad per unit (> 0: a negative gain inverts the loop)
    fuzzy.u_gain: 1.33
    # filter time constant on the error rate, s
    fuzzy.de_filter: 0.0
    # output when no rule fires (within the u universe)
    fuzzy.default_output: 0.0
    # integral action on e in the fuzzy outer loop, rad/(m s) (0 = off, as in the paper)
    fuzzy.integral_gain: 0.01
    # limit of that integral term, rad
    fuzzy.integral_limit: 0.1
    # [lo, hi] of e (e_gain * m); inputs are clipped to it
    fuzzy.e.universe: [-4.0, 4.0]
    # labels of the e sets
    fuzzy.e.labels: [NB, NS, Z, PS, PB]
    # one type per set: left_shoulder, right_shoulder, trapezoid, triangle
    fuzzy.e.types: [left_shoulder, triangle, triangle, triangle, right_shoulder]
    # the sets' points in order (triangle 3, trapezoid 4, shoulders 2)
    fuzzy.e.points: [-4.0, -2.0,
                     -4.0, -2.0, 0.0,
                     -2.0, 0.0, 2.0,
                     0.0, 2.0, 4.0,
                     2.0, 4.0]
    # [lo, hi] of de (de_gain * m/s); inputs are clipped to it
    fuzzy.de.universe: [-3.0, 3.0]
    # labels of the de sets
    fuzzy.de.labels: [NB, NS, Z, PS, PB]
    # one type per set: left_shoulder, right_shoulder, trapezoid, triangle
    fuzzy.de.types: [left_shoulder, triangle, triangle, triangle, right_shoulder]
    # the sets' points in order (triangle 3, trapezoid 4, shoulders 2)
    fuzzy.de.points: [-3.0, -1.5,
                      -3.0, -1.5, 0.0,
                      -1.5, 0.0, 1.5,
                      0.0, 1.5, 3.0,
                      1.5, 3.0]
    # [lo, hi] of u (unit of fuzzy output); inputs are clipped to it
    fuzzy.u.universe: [-0.1875, 0.1875]
    # labels of the u sets
    fuzzy.u.labels: [NVB, NB, NM, NS, Z, PS, PM, PB, PVB]
    # one type per set: left_shoulder, right_shoulder, trapezoid, triangle
    fuzzy.u.types: [triangle, triangle, triangle, triangle, triangle, triangle, triangle, triangle, triangle]
    # the sets' points in order (triangle 3, trapezoid 4, shoulders 2)
    fuzzy.u.points: [-0.1875, -0.15, -0.1125,
                     -0.15, -0.1125, -0.075,
                     -0.1125, -0.075, -0.0375,
                     -0.075, -0.0375, 0.0,
                     -0.0375, 0.0, 0.0375,
                     0.0, 0.0375, 0.075,
                     0.0375, 0.075, 0.1125,
                     0.075, 0.1125, 0.15,
                     0.1125, 0.15, 0.1875]
    # rule table: one string per e set, the output labels for each de set
    fuzzy.rules: # rows: e sets, columns: de sets
      - 'NVB NB NM NS Z'
      - 'NB NM NS Z PS'
      - 'NM NS Z PS PM'
      - 'NS Z PS PM PB'
      - 'Z PS PM PB PVB'
    # lead gain K (> 0: a negative gain inverts the loop)
    lead.gain: 1.0
    # lead T, s
    lead.time_constant: 2.0
    # lead alpha, 0 < alpha < 1
    lead.alpha: 0.4
    # refuse a lead whose high-frequency gain |K| / alpha exceeds this (0 = no bound)
    lead.max_hf_gain: 3.0
    # depth PID (mode pid) proportional gain (>= 0: a negative gain inverts the loop)
    outer_pid.kp: 0.15
    # depth PID (mode pid) integral gain, per s (>= 0)
    outer_pid.ki: 0.01
    # depth PID (mode pid) derivative gain, s (>= 0)
    outer_pid.kd: 0.3
    # depth PID (mode pid) derivative filter time constant, s
    outer_pid.derivative_filter: 0.0
    # none | clamp | back_calculation
    outer_pid.anti_windup: clamp
    # back-calculation time constant, s (0 = sqrt(Ti Td) or Ti)
    outer_pid.tracking_time: 0.0
    # measurement (no kick on setpoint steps) | error (the textbook ISA/parallel form,
    # MATLAB/Simulink's PID Controller block)
    outer_pid.derivative_on: measurement
    # pitch PID proportional gain (>= 0: a negative gain inverts the loop)
    inner_pid.kp: 1.806
    # pitch PID integral gain, per s (>= 0)
    inner_pid.ki: 1.736
    # pitch PID derivative gain, s (>= 0)
    inner_pid.kd: 2.002
    # pitch PID derivative filter time constant, s
    inner_pid.derivative_filter: 0.05
    # none | clamp | back_calculation
    inner_pid.anti_windup: back_calculation
    # back-calculation time constant, s (0 = sqrt(Ti Td) or Ti)
    inner_pid.tracking_time: 0.0
    # measurement (no kick on setpoint steps) | error (the textbook ISA/parallel form,
    # MATLAB/Simulink's PID Controller block)
    inner_pid.derivative_on: measurement
    # with speed_scheduling: the inner PID gains follow the table below over the measured speed
    # (linear interpolation, clamped at its ends) instead of inner_pid.kp/ki/kd; false = fixed
    # gains
    inner_pid.schedule.enabled: false
    # forward speeds of the inner PID table, m/s, strictly increasing
    inner_pid.schedule.speeds: [0.8, 1.0, 1.5, 2.0, 2.5, 3.0]
    # inner proportional gain at each speed
    inner_pid.schedule.kp: [1.806, 1.806, 1.806, 1.0211, 0.903, 1.806]
    # inner integral gain at each speed, per s (all 0 or all > 0)
    inner_pid.schedule.ki: [1.736, 1.736, 1.736, 0.9815, 0.868, 1.736]
    # inner derivative gain at each speed, s (all 0 or all > 0)
    inner_pid.schedule.kd: [2.002, 2.002, 2.002, 1.1319, 1.001, 2.002]
    # add theta_ff = -(z_ref_rate + T z_ref_accel) / U
    feedforward.enabled: true
    # U for the feed-forward (and the design speed of the scheduled gains), m/s
    feedforward.speed: 3.0
    # T of the reference-acceleration term, s
    feedforward.lead_time: 0.7
    # add the observer's heave estimate w / U to the pitch feed-forward (needs observer.enabled)
    heave_feedforward: true
    # use the measured forward speed (state.speed) in the feed-forward, observer and reference, and
    # scale the outer loop by U_design / U
    speed_scheduling: true
    # floor of the measured speed used by the scheduling, m/s
    min_speed: 1.0
    # the outer loop integrates only while |e| < this, m (0 = always)
    integral_band: 0.5
    # pitch envelope: look-ahead T, s, of the predicted pitch theta + T q; beyond pitch_limit it
    # pulls the bound of the pitch reference back (0 = off: the limit acts on the reference only)
    pitch_guard.time: 1.5
    # pitch envelope: rad of pitch reference taken back per rad of predicted excess over
    # pitch_limit
    pitch_guard.gain: 2.0
    # pitch envelope: x the time the fin needs to swing back through zero at delta_rate_limit (the
    # rate the monitor estimates once it has de-rated it), added to pitch_guard.time on the side
    # the fin pushes (0 = off)
    pitch_guard.brake: 0.0
    # with reference.speed_margin and speed_scheduling: the dive rate is planned from
    # min(pitch_limit, the pitch the fin can hold at U) (the table below) instead of pitch_limit
    # alone
    reference.hold_pitch.enabled: true
    # forward speeds of the holdable-pitch table, m/s, strictly increasing
    reference.hold_pitch.speeds: [0.5, 0.6, 0.8, 1.0, 1.5]
    # pitch the fin can hold in a steady dive at each speed, rad (loop_design --holdable)
    reference.hold_pitch.pitch: [0.1571, 0.2273, 0.4121, 0.6763, 1.5]
    # shape the depth target with the reference model (rate and acceleration limits); off = follow
    # the setpoint as given
    reference.enabled: true
    # natural frequency of the critically damped reference filter, rad/s
    reference.bandwidth: 0.55
    # limit of the reference depth rate, m/s
    reference.max_rate: 0.65
    # limit of the reference acceleration, m/s^2
    reference.max_accel: 0.25
    # rate limit <= margin U sin(pitch_limit) (0 = max_rate only)
    reference.speed_margin: 0.87
    # estimate depth, depth rate and heave with the Kalman filter and feed the loops its estimates
    # (off = raw measurements)
    observer.enabled: true
    # std of the depth measurement, m
    observer.depth_noise: 0.02
    # std of the pitch measurement, rad
    observer.pitch_noise: 0.001
    # std of the pitch-rate measurement, rad/s
    observer.pitch_rate_noise: 0.002
    # std of a measured depth rate, m/s
    observer.depth_rate_noise: 0.02
    # fuse the state's depth_rate (when a navigation system measures it)
    observer.use_depth_rate: false
    # unmodelled depth motion, m/s/sqrt(Hz)
    observer.depth_process_noise: 0.01
    # random walk of the heave disturbance, m/s/sqrt(s)
    observer.heave_process_noise: 0.006
    # std of the heave estimate after a reset, m/s
    observer.heave_initial_std: 0.1
    # below this forward speed the depth noise the filter assumes grows as depth_noise (speed /
    # U)^depth_noise_exponent (the outer gain grows as 1/U: less fin activity at low speed), m/s (0
    # = off)
    observer.depth_noise_speed: 2.0
    # exponent of that schedule
    observer.depth_noise_exponent: 1.8
    # wave filtering: a wave oscillator in the filter takes the wave-frequency depth motion out of
    # the depth and rate the loops use (they neither chase nor amplify waves)
    observer.wave_enabled: false
    # centre period of the wave model, s
    observer.wave_period: 8.0
    # relative damping of the wave oscillator (its band: larger = wider)
    observer.wave_damping: 0.5
    # std of the wave heave velocity, m/s
    observer.wave_std: 0.1
    # with the wave model: add this fraction of the estimated wave heave rate / U to the pitch
    # feed-forward (0 = the loop ignores the wave band; 0.5 takes about half of the wave motion
    # out)
    observer.wave_feedforward: 0.0
    # with the wave model: estimate the wave period (4-20 s, from the depth the pitch does not
    # explain) and gate the wave model and the wave feed-forward by the estimated wave amplitude
    # (nothing in calm water)
    observer.wave_adaptive: false
    # adaptive wave model: the gate opens from this wave amplitude (fully at twice it), m
    observer.wave_gate_amplitude: 0.02
    # adaptive wave model: at or below this speed no wave feed-forward (the fin cannot follow the
    # wave: it would only saturate), fully from 1.25x it, m/s (0 = at every speed)
    observer.wave_feedforward_min_speed: 0.0
    # adaptive wave model: the wave feed-forward uses the wave rate predicted this far ahead (the
    # pitch loop's lag) at the estimated period, s
    observer.wave_feedforward_lead: 0.0
    # state or setpoint older than this is stale, s (at most 10 s: a longer one is no watchdog)
    watchdog.timeout: 0.5
    # command sent while data is stale, rad
    failsafe.delta_s: 0.0
    # above this measured depth command a surfacing pitch whatever the setpoint, m (the depth
    # envelope: setpoint.max_depth <= this <= state.max_depth)
    failsafe.max_depth: 110.0
    # nose-up pitch reference of the depth-envelope failsafe, rad
    failsafe.surfacing_pitch: 0.2
    # a measured depth below this is rejected, m (<= 0: the surface must be accepted)
    state.min_depth: -5.0
    # a measured depth above this is rejected, m (> 0)
    state.max_depth: 1000.0
    # a pitch beyond this is rejected, rad
    state.max_abs_pitch: 1.5
    # timer/event trigger: a state whose stamp is older than this on arrival (clock of the node) is
    # rejected, s (0 = off)
    state.max_age: 0.5
    # timer/event trigger: a state stamped more than this ahead of the clock of the node is
    # rejected, s (0 = off)
    state.max_future: 0.5
    # the node's clock more than this behind its reading at the last accepted state means time went
    # back (restarted simulation, clock reset): an older stamp is then accepted and the loops re-
    # initialised bumplessly, s (0 = never: such samples are rejected)
    state.time_jump: 1.0
    # a measurement that does not change for this long is treated as stale, s (0 = off)
    state.frozen_timeout: 0.0
    # a setpoint older than this is stale (failsafe), s; 0 = a setpoint holds until replaced
    # (latched, e.g. one message from the command line)
    setpoint.timeout: 0.0
    # setpoints are clamped to at least this, m (>= 0: never a target above the surface)
    setpoint.min_depth: 0.0
    # setpoints are clamped to at most this, m
    setpoint.max_depth: 100.0
    # watch the stern plane (fin feedback when present, the limit-cycle detector) and de-rate the
    # loop on a finding (docs/actuator.md)
    actuator_monitor.enabled: true
    # use the measured fin angle (sensor_msgs/JointState) when it arrives: anti-windup on the real
    # angle and the fin checks
    actuator_monitor.feedback: true
    # topic of the fin feedback
    actuator_monitor.feedback_topic: joint_states
    # joint name of the stern plane in the fin feedback
    actuator_monitor.joint_name: stern_plane
    # a fin reading stamped more than this before the state is not used, s (in lockstep the reading
    # of the state's stamp is waited for, at least 2 wall s)
    actuator_monitor.feedback_timeout: 0.2
    # the stern plane's first-order lag as configured (what a healthy fin shows), s
    actuator_monitor.time_constant: 0.1
    # anti-windup window: the command may lead the measured angle by the configured lag at the rate
    # limit plus this, rad
    actuator_monitor.tracking_band: 0.05
    # a fin further than this behind the configured fin (predicted over 0.2 s) is behind, rad
    actuator_monitor.gap_band: 0.03
    # behind-but-moving samples needed for a slower or laggier finding, s
    actuator_monitor.evidence_time: 1.0
    # not moving while asked to for this long: stuck (or more limited), s
    actuator_monitor.stuck_time: 2.0
    # a rate or limit below (1 - this) x the configured one is a finding
    actuator_monitor.tolerance: 0.15
    # an effective lag above (1 + this) x actuator_monitor.time_constant is a finding
    actuator_monitor.lag_tolerance: 0.5
    # a rate or limit below this x the configured one is an ERROR (WARN above)
    actuator_monitor.error_ratio: 0.3
    # good evidence needed before one step of a de-rating is undone, s (doubled by each relapse)
    actuator_monitor.recover_time: 120.0
    # slower fin: outer gains x (observed / configured rate) ** this
    actuator_monitor.outer_gain_exponent: 0.75
    # laggier fin: inner gains x (tau_0 + this) / (tau + this), s
    actuator_monitor.lag_reference_time: 0.1
    # laggier fin: the inner gains are never de-rated below this fraction (0 = no floor; 0.5 with
    # the REMUS schedule inner_pid.schedule.*: lower gains lose its heave-pitch mode, a slow cycle
    # of metres; docs/schedule.md)
    actuator_monitor.min_inner_scale: 0.0
    # detect a limit cycle on the loop's own signals (no fin feedback needed) and de-rate on it
    limit_cycle.enabled: true
    # answer a detected cycle by de-rating (rate limit and outer gains x limit_cycle.step per
    # finding); false = report only (on the REMUS an established cycle outlives every de-rating
    # tried: docs/actuator.md)
    limit_cycle.derate: false
    # depth-error amplitude counted (crossings of +- this), m
    limit_cycle.min_amplitude: 0.05
    # shortest period of a limit cycle, s
    limit_cycle.min_period: 3.0
    # longest period of a limit cycle, s
    limit_cycle.max_period: 200.0
    # full cycles of a sustained oscillation before a finding
    limit_cycle.cycles: 3
    # fraction of the cycles the command must spend at its rate or amplitude limit
    limit_cycle.saturation_fraction: 0.05
    # each finding: delta_rate_limit and the outer gains x this
    limit_cycle.step: 0.7
    # de-rating steps before a cycle that persists is an ERROR
    limit_cycle.max_level: 4
    # without a cycle for this long one step is undone, s (doubled by each relapse)
    limit_cycle.recover_time: 600.0
    # timer (rate_hz) | event (a step on each state, latest setpoint: lowest latency) | state
    # (lockstep: a step per state once the setpoint of its stamp is in)
    trigger: timer
    # period of /diagnostics, s
    diagnostics_period: 0.5
    # hardware_id of the /diagnostics status: what tells vehicles apart (diagnostic_updater warns
    # while it is unset)
    diagnostics.hardware_id: none
    # header.frame_id of delta_s_cmd and controller_state: the body frame (FRD, marine convention)
    frame_id: base_link_frd
    # configure and activate (arm) at start, as the nav2 lifecycle manager's autostart; false:
    # start unconfigured and wait for `ros2 lifecycle set` (a vehicle armed by its mission manager)
    autostart: true
    # armed, waiting for the first state and setpoint is WARN (failsafe command) for this long
    # after activation, then ERROR, s (0 = WARN for ever)
    first_input_timeout: 10.0
    # publish controller_state every N-th control step (1 = every step)
    controller_state_decimation: 1

# ---- setpoint generator (auv_depth_control) ----
/**/setpoint:
  ros__parameters:
    # steps | sinusoid
    profile: steps
    # setpoint publication rate, Hz
    publish_rate_hz: 50.0
    # reference before the first step, m
    initial_depth: 0.0
    # step times, s (increasing)
    step_times: [0.0]
    # depth after each step time, m
    step_depths: [10.0]
    # sinusoid mean depth, m
    sine.offset: 10.0
    # sinusoid amplitude, m
    sine.amplitude: 5.0
    # sinusoid period, s
    sine.period: 60.0
    # rate limit of the reference, m/s (0 = off)
    max_rate: 0.0
    # references are clamped to at least this, m
    min_depth: 0.0
    # references are clamped to at most this, m
    max_depth: 100.0
    # send the reference rate as feed-forward: has_depth_rate and depth_rate of DepthSetpoint
    publish_depth_rate: true
    # timer (publish_rate_hz) | clock (one per /clock message)
    trigger: timer
    # clock time that counts as t = 0 of the profile, s; negative = the node's start time
    time_origin: 0.0

# ---- navigation adapter: Odometry or FluidPressure + Imu -> state (auv_depth_control) ----
/**/nav_adapter:
  ros__parameters:
    # odometry (nav_msgs/Odometry on odom) | pressure_imu (sensor_msgs/FluidPressure on pressure +
    # sensor_msgs/Imu on imu)
    source: odometry
    # header.frame_id of the published state: the body frame in the marine convention of its fields
    # (_frd: MAVROS/PX4 usage); empty = the source frame
    frame_id: base_link_frd
    # odometry: z of the water surface in ENU, m; depth = depth_datum - z (an ENU world frame), z +
    # depth_datum (a world frame named *_ned)
    depth_datum: 0.0
    # forward speed in the state (has_speed, speed): odometry (body-frame twist x of odom) | twist
    # (geometry_msgs/TwistWithCovarianceStamped on speed, a body frame: DVL) | auto (odometry with
    # source odometry, else twist) | none
    speed_source: auto
    # twist: the latest speed sample must be at most this much older or newer than the state, s
    max_speed_age: 0.5
    # pressure: water density rho, kg/m^3
    water_density: 1025.0
    # pressure: gravitational acceleration g, m/s^2
    gravity: 9.80665
    # pressure: absolute pressure at the surface p_atm, Pa; depth = (p - p_atm) / (rho g)
    atmospheric_pressure: 101325.0
    # pressure: time constant of the low-pass on the differenced depth, s (0 = raw difference)
    depth_rate_filter: 0.1
    # pressure: the latest Imu sample must be at most this much older or newer than the pressure
    # sample, s
    max_imu_age: 0.1

# The paper's configuration ("Fuzzy Logic Based Depth Control of an Autonomous Underwater
# Vehicle"), frozen: fuzzy + lead outer loop with the paper's membership functions and rule
# table, Ziegler-Nichols PID gains for table1, no feed-forward, no fuzzy integral, an ideal
# stern plane (no rate limit, no lag) and an ideal depth sensor. The main job
# (scripts/run_paper.sh) runs with this file; its numbers are the reproduction's, and a test
# checks that this file sets every parameter of every node, so a change of the schema
# defaults (config/autopilot.yaml, the vehicle configuration) never changes them.
# Units: SI and radians; depth positive down; pitch positive nose up.





# ---- plant simulator (auv_plant_sim) ----
/**/plant_sim:
  ros__parameters:
    # preset | coefficients | matrices
    model.source: preset
    # plant preset: paper_eq6, paper_eq8_9, table1, remus100 (remus100: the nonlinear REMUS 100
    # depth plane, parameters remus.*; the others are linear)
    model.preset: table1
    # pitch moment of inertia, kg m^2
    model.Iyy: 3.45
    # added inertia M_qdot, kg m^2
    model.M_qdot: -4.88
    # pitch damping M_q, N m s
    model.M_q: -6.87
    # pitch restoring M_theta, N m
    model.M_theta: -5.77
    # stern-plane moment M_delta_s, N m/rad
    model.M_delta_s: -3.46
    # forward speed, m/s
    model.U: 3.0
    # A (3x3 row major, state [q, z, theta]) when model.source = matrices
    model.A: [-0.825, 0.0, -0.693, 0.0, 0.0, -3.0, 1.0, 0.0, 0.0]
    # B (3) when model.source = matrices
    model.B: [-0.415, 0.0, 0.0]
    # (model.source heave_pitch only: an identified heave-pitch fit; unused here)
    model.heave_pitch.speed: 1.5
    model.heave_pitch.A: [-0.7786, 0.588, 0.0204, 4.428, -0.4803, -0.7018, 0.0, 1.0, 0.0]
    model.heave_pitch.B: [-0.2822, -1.587, 0.0]
    model.heave_pitch.drag: [-2.134, 0.6649, 5.938, -23.14]
    model.heave_pitch.depth_row: [1.0, -1.5]
    # scale factor on M_q (robustness studies)
    model.scale.m_q: 1.0
    # scale factor on M_theta
    model.scale.m_theta: 1.0
    # scale factor on M_delta_s
    model.scale.m_delta_s: 1.0
    # scale factor on U in z_dot = -U theta
    model.scale.u: 1.0
    # integration rate, Hz (wall-clock mode)
    sim.rate_hz: 100.0
    # state publication rate, Hz; in sim-time mode the lockstep period
    sim.publish_rate_hz: 50.0
    # wall (real time) | sim (publish /clock, lockstep)
    sim.clock_mode: wall
    # sim-time mode: stop after this many seconds (0 = never)
    sim.duration: 0.0
    # sim-time mode: wall seconds to wait for a command before stepping with the last one held
    sim.lockstep_timeout: 1.0
    # sim-time mode: start once the state topic has this many subscribers and delta_s_cmd a
    # publisher
    sim.wait_for_subscribers: 1
    # sim-time mode: lockstep participants (recorders, probes) the plant waits for, by node name
    # (the main job names its recorder in each run's file)
    sim.recorders: ''
    # sim-time mode: wall seconds a participant may stall the plant before the run stops (ERROR)
    sim.recorder_stall_limit: 30.0
    # initial depth, m
    initial.depth: 0.0
    # initial pitch, rad
    initial.pitch: 0.0
    # |delta_s| limit, rad (0 = the ideal actuator of the paper; commands beyond pi/2, the
    # mechanical range, are refused whatever it is)
    actuator.limit: 0.0
    # delta_s rate limit, rad/s (0 = off)
    actuator.rate_limit: 0.0
    # first-order actuator lag, s (0 = off)
    actuator.time_constant: 0.0
    # transport delay of the command (servo plus bus) before the limits and the lag, s (0 = off;
    # any value, not only whole plant steps)
    actuator.delay: 0.0
    # wall-clock mode: with no command for this long, apply actuator.failsafe_command (the
    # actuator-side failsafe), s (0 = off)
    # fault options and the fin feedback (joint_states): off / no fault in the paper
    actuator.stuck_after: -1.0
    fin_feedback.enabled: false
    fin_feedback.joint_name: stern_plane
    fin_feedback.noise_std: 0.0
    fin_feedback.resolution: 0.0
    actuator.command_timeout: 0.0
    # stern-plane angle applied after the command timeout, rad
    actuator.failsafe_command: 0.0
    # depth sensor noise std, m
    noise.depth_std: 0.0
    # depth sensor bias, m
    noise.depth_bias: 0.0
    # noise seed
    noise.seed: 0
    # pitch sensor noise std, rad
    noise.pitch_std: 0.0
    # pitch-rate sensor noise std, rad/s
    noise.pitch_rate_std: 0.0
    # depth sensor delay: it reports the true depth of t - depth_delay, s (0 = off)
    noise.depth_delay: 0.0
    # quantisation step of the reported depth, after noise, m (0 = off)
    noise.depth_resolution: 0.0
    # step added to the measured depth, m
    disturbance.output_depth: 0.0
    # its start time, s
    disturbance.output_depth_start: 0.0
    # pitch-moment step, N m
    disturbance.pitch_moment: 0.0
    # its start time, s
    disturbance.pitch_moment_start: 0.0
    # constant sinking rate, m/s (positive down)
    disturbance.heave_rate: 0.0
    # its start time, s
    disturbance.heave_rate_start: 0.0
    # linear presets: forward speed x this from disturbance.speed_scale_start on (a speed change
    # during the run)
    disturbance.speed_scale: 1.0
    # its start time, s
    disturbance.speed_scale_start: 0.0
    # regular heave wave: amplitude of the vertical water velocity A sin(2 pi t / T) from t = 0,
    # m/s (0 = off)
    disturbance.wave_amplitude: 0.0
    # its period T, s (> 0 when wave_amplitude is set)
    disturbance.wave_period: 0.0
    # commanded forward speed, m/s
    remus.speed: 1.5
    # surge first-order time constant, s (0 = speed prescribed exactly)
    remus.speed_time_constant: 5.0
    # time of a step of the speed command, s (< 0 = none)
    remus.speed_step_time: -1.0
    # speed commanded after that step, m/s
    remus.speed_step_value: 1.5
    # stern-plane stall angle, rad (an engineering estimate, not from Prestero)
    remus.fin.stall_angle: 0.349066
    # lift drop beyond stall (0 = lift saturates)
    remus.fin.post_stall_slope: 0.5
    # B - W, N (positive: buoyant)
    remus.trim.buoyancy_offset: 0.0
    # constant pitch moment, N m (positive nose up)
    remus.trim.pitch_moment: 0.0

# ---- depth controller (auv_depth_control) ----
/**/depth_controller:
  ros__parameters:
    # outer loop: fuzzy_lead | fuzzy | pid
    mode: fuzzy_lead
    # control rate, Hz
    rate_hz: 50.0
    # limit on the pitch reference, rad
    pitch_limit: 0.35
    # limit on |delta_s|, rad
    delta_limit: 0.4
    # limit on the delta_s rate, rad/s (0 = off)
    delta_rate_limit: 0.0
    # decay time of the bumpless-transfer offset, s
    bumpless_time: 2.0
    # scaling of the depth error into the e universe, 1/m
    fuzzy.e_gain: 2.0
    # scaling of the error rate into the de universe, s/m
    fuzzy.de_gain: 1.0
    # scaling of the fuzzy output, rad per unit
    fuzzy.u_gain: 3.0
    # filter time constant on the error rate, s
    fuzzy.de_filter: 0.0
    # output when no rule fires
    fuzzy.default_output: 0.0
    # integral action on e in the fuzzy outer loop, rad/(m s) (0 = off, as in the paper)
    fuzzy.integral_gain: 0.0
    # limit of that integral term, rad
    fuzzy.integral_limit: 0.2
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
    # lead gain K
    lead.gain: 1.0
    # lead T, s
    lead.time_constant: 2.0
    # lead alpha, 0 < alpha < 1
    lead.alpha: 0.1
    # refuse a lead whose high-frequency gain |K| / alpha exceeds this (0 = no bound)
    lead.max_hf_gain: 0.0
    # depth PID (mode pid) proportional gain
    outer_pid.kp: 0.1908
    # depth PID (mode pid) integral gain, per s
    outer_pid.ki: 0.1327
    # depth PID (mode pid) derivative gain, s
    outer_pid.kd: 0.06861
    # depth PID (mode pid) derivative filter time constant, s
    outer_pid.derivative_filter: 0.03595
    # none | clamp | back_calculation
    outer_pid.anti_windup: back_calculation
    # back-calculation time constant, s (0 = sqrt(Ti Td) or Ti)
    outer_pid.tracking_time: 0.0
    # pitch PID proportional gain
    inner_pid.kp: 9.602
    # pitch PID integral gain, per s
    inner_pid.ki: 10.52
    # pitch PID derivative gain, s
    inner_pid.kd: 2.191
    # pitch PID derivative filter time constant, s
    inner_pid.derivative_filter: 0.02282
    # none | clamp | back_calculation
    inner_pid.anti_windup: back_calculation
    # back-calculation time constant, s (0 = sqrt(Ti Td) or Ti)
    inner_pid.tracking_time: 0.0
    # with speed_scheduling: the inner PID gains follow the table below over the measured speed
    # (linear interpolation, clamped at its ends) instead of inner_pid.kp/ki/kd; false = fixed
    # gains
    inner_pid.schedule.enabled: false
    # forward speeds of the inner PID table, m/s, strictly increasing
    inner_pid.schedule.speeds: [3.0]
    # inner proportional gain at each speed
    inner_pid.schedule.kp: [9.602]
    # inner integral gain at each speed, per s (all 0 or all > 0)
    inner_pid.schedule.ki: [10.52]
    # inner derivative gain at each speed, s (all 0 or all > 0)
    inner_pid.schedule.kd: [2.191]
    # add theta_ff = -(z_ref_rate + T z_ref_accel) / U
    feedforward.enabled: false
    # U for the feed-forward (and the design speed of the scheduled gains), m/s
    feedforward.speed: 3.0
    # T of the reference-acceleration term, s
    feedforward.lead_time: 0.0
    # add the observer's heave estimate w / U to the pitch feed-forward (needs observer.enabled)
    heave_feedforward: false
    # use the measured forward speed (state.speed) in the feed-forward, observer and reference, and
    # scale the outer loop by U_design / U
    speed_scheduling: false
    # floor of the measured speed used by the scheduling, m/s
    min_speed: 0.5
    # the outer loop integrates only while |e| < this, m (0 = always)
    integral_band: 0.0
    # pitch envelope (h17d, added after this file froze): off in the paper's configuration
    pitch_guard.time: 0.0
    pitch_guard.gain: 2.0
    pitch_guard.brake: 0.0
    reference.hold_pitch.enabled: false
    reference.hold_pitch.speeds: [0.5, 0.6, 0.8, 1.0, 1.5]
    reference.hold_pitch.pitch: [0.1571, 0.2273, 0.4121, 0.6763, 1.5]
    # shape the depth target with the reference model (rate and acceleration limits); off = follow
    # the setpoint as given
    reference.enabled: false
    # natural frequency of the critically damped reference filter, rad/s
    reference.bandwidth: 0.5
    # limit of the reference depth rate, m/s
    reference.max_rate: 1.0
    # limit of the reference acceleration, m/s^2
    reference.max_accel: 0.1
    # rate limit <= margin U sin(pitch_limit) (0 = max_rate only)
    reference.speed_margin: 0.0
    # estimate depth, depth rate and heave with the Kalman filter and feed the loops its estimates
    # (off = raw measurements)
    observer.enabled: false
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
    observer.heave_process_noise: 0.002
    # std of the heave estimate after a reset, m/s
    observer.heave_initial_std: 0.1
    # depth noise over speed (off in the paper's configuration)
    observer.depth_noise_speed: 0.0
    observer.depth_noise_exponent: 1.25
    # wave filtering: a wave oscillator in the filter takes the wave-frequency depth motion out of
    # the depth and rate the loops use (they neither chase nor amplify waves)
    observer.wave_enabled: false
    # centre period of the wave model, s
    observer.wave_period: 8.0
    # relative damping of the wave oscillator (its band: larger = wider)
    observer.wave_damping: 0.5
    # std of the wave heave velocity, m/s
    observer.wave_std: 0.1
    # fraction of the estimated wave heave rate fed forward (off)
    observer.wave_feedforward: 0.0
    observer.wave_adaptive: false
    observer.wave_gate_amplitude: 0.02
    observer.wave_feedforward_min_speed: 0.0
    observer.wave_feedforward_lead: 0.0
    # state or setpoint older than this is stale, s
    watchdog.timeout: 0.5
    # command sent while data is stale, rad
    failsafe.delta_s: 0.0
    # above this measured depth command a surfacing pitch whatever the setpoint, m
    failsafe.max_depth: 200.0
    # nose-up pitch reference of the depth-envelope failsafe, rad
    failsafe.surfacing_pitch: 0.2
    # a measured depth below this is rejected, m
    state.min_depth: -5.0
    # a measured depth above this is rejected, m
    state.max_depth: 1000.0
    # a pitch beyond this is rejected, rad
    state.max_abs_pitch: 1.5
    # timer/event trigger: a state whose stamp is older than this on arrival (clock of the node) is
    # rejected, s (0 = off)
    state.max_age: 0.0
    # timer/event trigger: a state stamped more than this ahead of the clock of the node is
    # rejected, s (0 = off)
    state.max_future: 0.5
    # a state stamped more than this before the last accepted one means the clock went back
    # (restarted simulation): accepted, the loops re-initialised bumplessly, s (0 = never: such
    # samples are rejected)
    state.time_jump: 1.0
    # a measurement that does not change for this long is treated as stale, s (0 = off)
    state.frozen_timeout: 0.0
    # a setpoint older than this is stale (failsafe), s; 0 = a setpoint holds until replaced
    # (latched, e.g. one message from the command line)
    setpoint.timeout: 0.0
    # setpoints are clamped to at least this, m
    setpoint.min_depth: 0.0
    # setpoints are clamped to at most this, m
    setpoint.max_depth: 100.0
    # actuator awareness (fin feedback, limit-cycle detector, de-rating): off in the paper
    actuator_monitor.enabled: false
    actuator_monitor.feedback: false
    actuator_monitor.feedback_topic: joint_states
    actuator_monitor.joint_name: stern_plane
    actuator_monitor.feedback_timeout: 0.2
    actuator_monitor.time_constant: 0.0
    actuator_monitor.tracking_band: 0.05
    actuator_monitor.gap_band: 0.03
    actuator_monitor.evidence_time: 1.0
    actuator_monitor.stuck_time: 2.0
    actuator_monitor.tolerance: 0.15
    actuator_monitor.lag_tolerance: 0.5
    actuator_monitor.error_ratio: 0.3
    actuator_monitor.recover_time: 120.0
    actuator_monitor.outer_gain_exponent: 0.75
    actuator_monitor.lag_reference_time: 0.1
    actuator_monitor.min_inner_scale: 0.0
    limit_cycle.enabled: false
    limit_cycle.derate: false
    limit_cycle.min_amplitude: 0.05
    limit_cycle.min_period: 3.0
    limit_cycle.max_period: 200.0
    limit_cycle.cycles: 3
    limit_cycle.saturation_fraction: 0.05
    limit_cycle.step: 0.7
    limit_cycle.max_level: 4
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
    # (REP 103 suffix _frd); empty = the source frame
    frame_id: base_link_frd
    # odometry: z of the water surface in the odometry world frame (ENU), m; depth = depth_datum -
    # z
    depth_datum: 0.0
    # forward speed in the state (has_speed, speed): odometry (body-frame twist x of odom) | twist
    # (geometry_msgs/TwistWithCovarianceStamped on speed, a body frame: DVL) | auto (odometry
    # with source odometry, else twist) | none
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

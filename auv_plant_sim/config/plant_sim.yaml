# The simulator side with the schema defaults: the plant_sim node
# (share/auv_plant_sim/config). Load it with the controller's autopilot.yaml
# (share/auv_depth_control/config) and, for simulation-time lockstep, sim_lockstep.yaml.
# Generated from the node schemas by tools/generate_params.py: edit the schemas, not this
# file (a test fails when they drift apart). Units: SI and radians; depth positive down; pitch
# positive nose up (marine convention, see docs/design.md "Conventions").

# ---- plant simulator (auv_plant_sim) ----
/**/plant_sim:
  ros__parameters:
    # preset | coefficients | matrices | heave_pitch (an identified heave-pitch fit,
    # model.heave_pitch.*: what identify writes)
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
    # forward speed of the fit, m/s
    model.heave_pitch.speed: 1.5
    # A (3x3 row major, states [w, q, theta]) when model.source = heave_pitch
    model.heave_pitch.A: [-0.7786, 0.588, 0.0204, 4.428, -0.4803, -0.7018, 0.0, 1.0, 0.0]
    # B (3), stern plane
    model.heave_pitch.B: [-0.2822, -1.587, 0.0]
    # cross-flow drag [Z_ww, Z_qq, M_ww, M_qq] (per w|w|, q|q|)
    model.heave_pitch.drag: [-2.134, 0.6649, 5.938, -23.14]
    # z_dot = a_zw w + a_ztheta theta: [a_zw, a_ztheta]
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
    # sim-time mode: comma-separated node names (relative to the plant's namespace, or absolute) of
    # the recorders and probes that publish recorder_progress; the plant starts once each reports
    # matched and steps only while each keeps up; reports from other names are refused
    sim.recorders: ''
    # sim-time mode: wall seconds the plant waits for a participant that falls behind (a WARN every
    # second) before it stops the run with an ERROR (the bag is then marked incomplete)
    sim.recorder_stall_limit: 30.0
    # initial depth, m
    initial.depth: 0.0
    # initial pitch, rad
    initial.pitch: 0.0
    # |delta_s| limit, rad (0 = the ideal actuator of the paper; commands beyond pi/2, the
    # mechanical range, are refused whatever it is)
    actuator.limit: 0.4
    # delta_s rate limit, rad/s (0 = off)
    actuator.rate_limit: 0.5
    # first-order actuator lag, s (0 = off)
    actuator.time_constant: 0.1
    # transport delay of the command (servo plus bus) before the limits and the lag, s (0 = off;
    # any value, not only whole plant steps)
    actuator.delay: 0.0
    # fault: from this time on the stern plane stays where it is whatever the command, s (< 0 =
    # never)
    actuator.stuck_after: -1.0
    # publish the measured stern-plane angle (sensor_msgs/JointState on joint_states, at the state
    # rate)
    fin_feedback.enabled: true
    # name of the joint in joint_states
    fin_feedback.joint_name: stern_plane
    # encoder noise std, rad
    fin_feedback.noise_std: 0.0
    # encoder resolution (quantisation step), rad (0 = continuous)
    fin_feedback.resolution: 0.0
    # wall-clock mode: with no command for this long, apply actuator.failsafe_command (the
    # actuator-side failsafe), s (0 = off)
    actuator.command_timeout: 0.5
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

# Overlay for deterministic simulation-time runs: load after autopilot.yaml.
# The plant owns the clock (publishes /clock) and steps in lockstep with the controller.
/**/plant_sim:
  ros__parameters:
    sim.clock_mode: sim
    sim.publish_rate_hz: 50.0
/**/depth_controller:
  ros__parameters:
    use_sim_time: true
    trigger: state
/**/setpoint:
  ros__parameters:
    use_sim_time: true
    trigger: clock
    time_origin: 0.0

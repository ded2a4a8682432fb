# The REMUS 100's controller overlay: put it after config/autopilot.yaml
#     --ros-args --params-file config/autopilot.yaml \
#                --params-file <share>/auv_depth_control/config/vehicles/remus100.yaml
# Only the keys that differ from autopilot.yaml (the schema defaults); everything else stays.
#
# What it is: the inner (pitch) PID takes its gains from the speed table
# inner_pid.schedule.* (shipped in autopilot.yaml, off there) instead of the fixed gains, and
# the actuator monitor's de-rating of the inner loop for a laggier fin or a command delay
# stops at 0.5x (without the floor it can take the table's 2.5 m/s point to ~0.29x, into a
# slow cycle).
# How it was chosen (docs/schedule.md): on the REMUS 100 at 2.0-2.5 m/s with a 0.2 rad/s fin
# and/or an 80 ms command delay the fixed gains cycle (0.34-1.7 m hold, up to 19.6 %
# overshoot); the table's 2.5 m/s point (0.5x the fixed gains) has the lowest full-model Ms of
# the multiples tried (2.6 against 3.4 fixed, 38 at 0.36x, unstable at 0.25x), and the floor
# 0.5 is that same multiple. It is a per-vehicle file, not the default, because the same table
# costs table1 (the paper's linear plant) its issue-9 robustness case at U x0.7 (0.054 m
# peak-to-peak against 0.03 m).
# Verify (the envelope table, every case, both modes; the result is
# docs/acceptance_envelope_remus.md):
#     nice -n 10 python -m auv_plant_sim.studies.envelope_remus \
#         --params-file auv_depth_control/config/vehicles/remus100.yaml \
#         --out docs/acceptance_envelope_remus.md
/**/depth_controller:
  ros__parameters:
    inner_pid.schedule.enabled: true
    actuator_monitor.min_inner_scale: 0.5

# The REMUS 100's controller overlay: put it after config/autopilot.yaml
#     --ros-args --params-file config/autopilot.yaml \
#                --params-file <share>/auv_depth_control/config/vehicles/remus100.yaml
# Only the keys that differ from autopilot.yaml (the schema defaults); everything else stays.
#
# What it is: the inner (pitch) PID takes its gains from the speed table inner_pid.schedule.*
# (shipped in autopilot.yaml, off there) instead of the fixed gains: the fixed gains up to
# 1.5 m/s, less above (0.5x at 2.5 m/s), as the REMUS's fin authority grows with U^2.
# How it was chosen (docs/schedule.md): with the fixed gains the REMUS cycles at 2.0-2.5 m/s
# with a 0.2 rad/s fin and/or an 80 ms command delay (0.06-1.7 m hold, up to 19.6 %
# overshoot); the table's 2.5 m/s point has the lowest full-model Ms of the multiples tried
# (2.6 against 3.4 fixed, 38 at 0.36x, unstable at 0.25x). The whole envelope (both modes,
# 5 speeds, fin 0.5/0.2 rad/s, delay 0/0.08 s; main dbfffce + min_speed 1.0, h17p): 131 of
# 160 criteria against 106 with autopilot.yaml alone, none worse (on 660e1d9: 125 / 102).
# On table1 (envelope_remus --presets table1) it meets 93 of 96 against 88; it is still not
# the default there because of issue 9's allx0.7 case (below). actuator_monitor.min_inner_scale
# (the floor of the de-rating, 0.5 tried) is NOT set: before h17w's observer change it broke
# both modes at 1.5 m/s with a 0.2 rad/s fin behind 80 ms (0.16 -> 4.2 %, 1.1 -> 3.2 %); on
# 660e1d9 it no longer does (0.17 / 1.30 %) but does not fix the one overshoot left either
# (fuzzy, 2.5 m/s, same fin and delay: 8.5 % with it, 9.8 % without).
# It is a per-vehicle file, not the default, because the same table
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

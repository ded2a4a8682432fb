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
# 5 speeds, fin 0.5/0.2 rad/s, delay 0/0.08 s): 98 of 160 criteria against 73 with
# autopilot.yaml alone, and no cell worse. actuator_monitor.min_inner_scale: 0.5 (the floor of
# the de-rating) is NOT set: it fixes fuzzy at 2.5 m/s, 0.2 rad/s fin behind 80 ms (9.8 ->
# 1.3 % overshoot) but breaks both modes at 1.5 m/s with the same fin and delay (0.16 -> 4.2 %,
# 1.1 -> 3.2 %): 97 of 160. It is a per-vehicle file, not the default, because the same table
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

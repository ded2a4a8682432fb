# Vertical-plane (depth and pitch) state of the vehicle, as measured or simulated.
# Depth is measured from the free surface, positive down (NED-like z). Pitch follows the
# REP 103 body frame (x forward, y left, z up): a positive pitch raises the nose.

# header.stamp: time at which the sample was taken (not when it was published).
# header.frame_id: frame the attitude refers to, e.g. "base_link".
std_msgs/Header header

# Depth of the vehicle's reference point below the surface [m]; positive down, 0 at the surface.
float64 depth
# Time derivative of depth [m/s]; positive while descending.
float64 depth_rate
# Pitch angle theta [rad]; positive nose up (the sign the depth-plane model uses).
float64 pitch
# Pitch rate q [rad/s]; positive for a nose-up rotation.
float64 pitch_rate
# Forward (surge) speed u through the water [m/s], body x; valid only when has_speed is true.
# The controller schedules its speed-dependent terms on it (parameter speed_scheduling).
bool has_speed
float64 speed

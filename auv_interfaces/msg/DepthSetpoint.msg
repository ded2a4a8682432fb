# Depth set-point for the depth autopilot.

# header.stamp: time the set-point was issued.
std_msgs/Header header

# Desired depth [m]; positive down from the surface (marine convention, as DepthPlaneState).
float64 depth
# True when depth_rate carries a feed-forward value; false means ignore depth_rate.
bool has_depth_rate
# Optional desired depth rate (feed-forward) [m/s]; positive descending.
# Used only when has_depth_rate is true.
float64 depth_rate

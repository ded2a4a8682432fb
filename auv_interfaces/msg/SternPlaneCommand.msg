# Stern-plane (elevator) angle command for the depth plane.

# header.stamp: time the command was computed.
# header.frame_id: the vehicle body frame (FRD) the command is for; may be empty.
std_msgs/Header header

# Stern-plane angle delta_s [rad]; a positive angle pitches the nose down and the vehicle dives
# (marine convention, as in DepthPlaneState).
float64 delta_s

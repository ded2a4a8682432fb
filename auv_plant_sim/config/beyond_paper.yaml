# Overlay beyond the paper (load after paper.yaml): depth-rate feed-forward from the
# reference (theta_ff = -z_ref_rate / U) and integral action in the fuzzy outer loop, so that
# fuzzy + lead also rejects a constant heave (sinking) disturbance.
/**/depth_controller:
  ros__parameters:
    feedforward.enabled: true
    feedforward.speed: 3.0
    fuzzy.integral_gain: 0.01
    fuzzy.integral_limit: 0.2

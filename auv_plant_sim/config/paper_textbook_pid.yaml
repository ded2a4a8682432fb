# Overlay on config/paper.yaml: the paper's Ziegler-Nichols PID loops in the textbook form its
# tools most likely ran (MATLAB/Simulink's PID Controller block: parallel form
# kp + ki/s + kd s/(tf s + 1) acting on the error, so a setpoint change goes through the
# derivative too), with the block's clamping anti-windup (integration stops while the output
# is saturated in the direction the error pushes; the block's own default is no output limit
# and no anti-windup, but the pitch reference here is limited to pitch_limit, and without
# anti-windup a Z-N PID winds up on the 10 m step: 104 % overshoot). Same gains as paper.yaml.
#   experiment --base paper.yaml --params-file paper_textbook_pid.yaml --modes pid
/**/depth_controller:
  ros__parameters:
    outer_pid.derivative_on: error
    outer_pid.anti_windup: clamp
    inner_pid.derivative_on: error
    inner_pid.anti_windup: clamp

# Ziegler-Nichols gains for plant preset 'paper_eq8_9' (zn_tune)
# inner: reaction curve (no finite ultimate gain under P control): K=6.02899, L=0.45788 s, T=2.19032 s
# outer: ultimate cycle with the inner loop closed: Ku=0.316356 rad/m, Pu=2.88541 s
/**/depth_controller:
  ros__parameters:
    inner_pid.kp: 0.952122
    inner_pid.ki: 1.03971
    inner_pid.kd: 0.217979
    inner_pid.derivative_filter: 0.022894
    outer_pid.kp: 0.189814
    outer_pid.ki: 0.131568
    outer_pid.kd: 0.0684613
    outer_pid.derivative_filter: 0.0360676

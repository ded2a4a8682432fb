# Ziegler-Nichols gains for plant preset 'table1' (zn_tune)
# inner: reaction curve (no finite ultimate gain under P control): K=0.599653, L=0.456405 s, T=2.19 s
# outer: ultimate cycle with the inner loop closed: Ku=0.31807 rad/m, Pu=2.87602 s
/**/depth_controller:
  ros__parameters:
    inner_pid.kp: 9.6023
    inner_pid.ki: 10.5195
    inner_pid.kd: 2.19127
    inner_pid.derivative_filter: 0.0228202
    outer_pid.kp: 0.190842
    outer_pid.ki: 0.132712
    outer_pid.kd: 0.0686082
    outer_pid.derivative_filter: 0.0359503

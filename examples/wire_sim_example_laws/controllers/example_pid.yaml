# PID on the output angle (plug-in law example_pid of the wire-sim-example-laws package): the PD
# of config/controllers/pd.yaml plus an integral that removes the steady error left by friction.
law: example_pid
sample_period: 0.0002
coefficients:
  kp: 6.0                          # 1/rad
  ki: 40.0                         # 1/(rad s): 48 deg phase margin (experiment.linear_loop)
  kd: 0.01                         # s/rad
  derivative_time_constant: 0.003  # s
  tracking_time_constant: 0.05     # s: anti-windup back-calculation

# Adaptive-gain PD on the output angle (plug-in law example_adaptive of wire-sim-example-laws):
# the proportional gain grows with the squared error from kp up to max_gain and leaks back.
law: example_adaptive
sample_period: 0.0002
coefficients:
  kp: 3.0                          # 1/rad
  max_gain: 6.0                    # 1/rad: the PD gain of config/controllers/pd.yaml
  adaptation_rate: 200.0           # 1/(rad^3 s)
  leakage: 0.2                     # 1/s
  kd: 0.01                         # s/rad
  derivative_time_constant: 0.003  # s

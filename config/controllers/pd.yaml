# PD position law on the output angle (the outer loop of the observer-based controller).
# Gains chosen on the linear model of eq. (2): 6.0 dB gain margin, 51 deg phase margin,
# crossover 179 rad/s, well below the 538 rad/s wire resonance.
law: pd
sample_period: 0.0002
coefficients:
  kp: 6.0                          # 1/rad: 1 rad of error asks for 6x full force
  kd: 0.01                         # s/rad
  derivative_time_constant: 0.003  # s

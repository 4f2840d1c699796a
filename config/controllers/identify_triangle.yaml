# Friction and backlash test of the identification experiment (docs/identification.md): the
# stabilizing PD loop of identify.yaml alone, on a slow triangle (velocity reversals at 1 rad/s):
#   wire-sim run --law identify_triangle --reference triangle --amplitude 1 --offset 0 \
#       --frequency 0.25 --duration 8 --bag bags/ident_triangle
law: pd
sample_period: 0.0002
coefficients:
  kp: 1.0
  kd: 0.01
  derivative_time_constant: 0.003

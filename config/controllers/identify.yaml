# Identification experiment (paper section 2; docs/identification.md): a low-bandwidth PD loop
# keeps the integrating plant in range while a Schroeder multisine, added at the actuator input,
# drives the wire through its 538 rad/s resonance. Run it on a slow +-10 rad triangle so that
# both masses keep sliding one way between reversals (Coulomb friction is then a constant force):
#   wire-sim run --law identify --reference triangle --amplitude 10 --offset 0 --frequency 0.2 \
#       --duration 10.5 --bag bags/ident
# Peak command: 0.25 of excitation + the PD's at most ~0.6 on that sweep, inside the 17 N limit.
law: identify
sample_period: 0.0002
coefficients:
  stabilizer:          # the same loop as identify_triangle.yaml
    law: pd
    coefficients: {kp: 1.0, kd: 0.01, derivative_time_constant: 0.003}
  excitation:          # 2 .. 300 Hz lines every 2 Hz, 0.5 s periods, 10 s
    shape: multisine
    f0: 2.0
    f1: 300.0
    resolution: 2.0
    amplitude: 0.25
    periods: 20
  start: 0.5           # s of the stabilizer alone first (one excitation period)

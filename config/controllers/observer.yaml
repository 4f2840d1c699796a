# Written by wire_core.tuning (rerun: wire-sim tune observer); do not edit by hand.
# Coefficients are exact (repr floats); computed results in provenance have 6 significant digits.
law: observer
sample_period: 0.0002
coefficients:
  kp: 6.0
  kd: 0.005
  derivative_time_constant: 0.003
  filter_order: 3.0
  filter_cutoff: 100.0
  nominal_mass: 0.6263967709507421
  force_constant: 17.0
  angle_per_metre: 200.0
provenance:
  method: 'wire_core.tuning.tune_observer: exhaustive grid, linear screen, nonlinear confirmation'
  plant:
    identified_from: eq. (2)
    numerator: [5608.0, 7852444.0]
    denominator: [1.0, 364.0, 320733.0, 43960000.0, 0.0]
    force_constant: 17.0
    motor_mass: 0.6047833063948099
    load_mass: 0.02161346455593216
  nominal_model: P_M = k_f k_t / (M_n s^2), M_n = M + L (output-angle coordinate)
  linear_check: eq. (1) ZOH at 0.0002 s with the law's linear_model(); output delay and sensor quantization
    ignored
  grid:
    filter_order: [2.0, 3.0]
    filter_cutoff: [20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0]
    kp: [0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0]
    kd: [0.005, 0.01, 0.02, 0.03, 0.04]
  fixed:
    derivative_time_constant: 0.003
  objective: maximize |L| at 3.14159 rad/s (0.5 Hz), loop broken at the plant input
  constraints:
    gain_margin_db: 6.0
    phase_margin_deg: 30.0
    command_noise_rms: 0.01
    step_overshoot_percent: 20.0
  candidates: 560
  stable: 514
  feasible: 106
  confirmation_criteria:
    duration: 2.0
    max_candidates: 8
    friction_only_steady_state_error: 0.003
    full_plant_late_error: 0.1
  confirmations:
  - rank: 1
    coefficients:
      filter_order: 3.0
      filter_cutoff: 100.0
      kp: 6.0
      kd: 0.005
    friction_only_steady_state_error: 0.000606339
    passed: true
    full_plant_steady_state_error: 0.0197217
    full_plant_overshoot_percent: 18.7827
    full_plant_rms_error: 0.156584
  chosen:
    rank: 1
    pole_radius: 0.991226
    gain_margin_up_db: 7.10282
    gain_margin_down_db: 87.1981
    phase_margin_deg: 46.1218
    crossover_rad_s: 165.536
    gain_at_fundamental_db: 57.3923
    command_noise_rms: 0.00334669
    step_overshoot_percent: 18.3074
    step_final_value: 1.0

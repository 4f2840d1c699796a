# Written by wire_core.tuning (rerun: wire-sim tune smc); do not edit by hand.
# Coefficients are exact (repr floats); computed results in provenance have 6 significant digits.
law: smc
sample_period: 0.001
coefficients:
  design_period: 0.001
  model_a: [[0.9956802318512824, 0.000920924844785905, 0.004319768148717583, 4.583888340314717e-06], [
      -7.913470120701226, 0.8451093739651472, 7.913470120701226, 0.009971351329303458], [0.127474598886836,
      0.00012826537547582992, 0.8725254011131638, 0.0008653331618686498], [240.4542105568641, 0.27901620355933454,
      -240.4542105568641, 0.7007996030300585]]
  model_b: [1.3306153357948501e-05, 0.025886498843174312, 1.1434742270373041e-06, 0.003605442412237636]
  model_c: [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 200.0, 0.0]]
  kalman_gain: [[0.0012521821736529311, 0.006757077714778233], [0.6666208471921157, 1.9299912639953707],
    [0.0003040684971650208, 0.0038586531841177775], [0.48214335492793753, 2.693758397801202]]
  hyperplane: [212.91771096451507, 4.469571763423117, -12.91771096451508, 0.03391878878731456]
  reference_state: [0.005, 0.0, 0.005, 0.0]
  switching_gain: 0.5
  boundary_layer: 0.11864220116815956
provenance:
  method: 'wire_core.tuning.tune_smc: LQ hyperplane on the regular form, steady-state Kalman filter'
  plant:
    identified_from: eq. (2)
    numerator: [5608.0, 7852444.0]
    denominator: [1.0, 364.0, 320733.0, 43960000.0, 0.0]
    force_constant: 17.0
    motor_mass: 0.6047833063948099
    load_mass: 0.02161346455593216
  design:
    sample_period: 0.001
    state_weights: [0.0, 0.0005, 1.0, 0.0]
    process_noise_rms: 0.1
    switching_gain: 0.5
    reaching_pole: 0.5
  measurement_noise_variance: [2.083333333333333e-08, 1.875e-07]
  hyperplane_times_b: 0.118642
  sliding_poles_rad_s: [[-44.415, 0.0], [-102.222, -520.606], [-102.222, 520.606]]
  estimator_poles_rad_s: [[-636.355, -300.835], [-636.355, 300.835], [-285.788, -806.498], [-285.788,
      806.498]]
  linear_check:
    pole_radius: 0.956557
    gain_margin_up_db: 10.8451
    gain_margin_down_db: .inf
    phase_margin_deg: 94.583
    crossover_rad_s: 140.194
    gain_at_fundamental_db: 28.403
    command_noise_rms: 0.0221215
    step_overshoot_percent: 0.0
    step_final_value: 1.0
  confirmation:
    duration: 2.0
    late_error_limit: 0.3
    steady_state_error: 0.155282
    overshoot_percent: 0.0
    rms_error: 0.229618

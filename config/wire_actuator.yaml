# ROS parameters of the whole graph, in the standard form (node name: ros__parameters:).
#   wire-sim run --params config/wire_actuator.yaml
#   ros2 run wire_plant_node wire_plant_node --ros-args --params-file config/wire_actuator.yaml
# Values here are the defaults; see docs/contract.md for units and meaning.
wire_plant:
  ros__parameters:
    tick: 0.0002               # s
    duration: 4.0              # s of simulated time; 0 = until stopped
    real_time_factor: 0.0      # 0 = as fast as possible, 1 = paced to the wall clock
    peer_timeout: 10.0         # s of wall time without dsp/pwm before the run stops (bridge gone)
    # plant (identified from eq. (2) with k_f = 17 N; docs/plant-model.md)
    motor_mass: 0.6047833063948099          # kg
    load_mass: 0.02161346455593216         # kg
    motor_damping: 95.17036988738792        # N s/m
    wire_stiffness: 6037.819277955335       # N/m
    wire_damping: 4.312044824614288         # N s/m
    force_constant: 17.0       # N per unit command
    max_force: 17.0            # N
    coulomb_friction: 6.0      # N, on the motor
    load_coulomb_friction: 0.1 # N, on the load (output pulley bearing)
    backlash: 0.0003           # m, total dead zone
    load_pulley_radius: 0.005  # m
    faults:                    # injected plant faults (docs/faults.md); these values: none
      extra_backlash: 0.0      # m of extra wire slack
      friction_spike: 0.0      # N added to the motor's Coulomb friction
      start: 0.0               # s
      duration: 0.0            # s; 0 = to the end of the run
dsp_bridge:
  ros__parameters:
    tick: 0.0002
    sample_period: 0.0002      # s; the controller's command overrides it with the active law's
    adc_conversion: 5.0e-06    # s
    dac_conversion: 5.0e-06    # s
    compute_time: 0.0          # s, modelled compute time of the law inside the tick
    dac_bits: 12
    watchdog_timeout: 3.0      # s of wall time without the controller's answer: PWM to zero, fault latched
    motor_sensor:
      full_scale: 0.1          # m
      resolution: 0.0005       # m
      bits: 14
      noise: 0.0               # m rms, the sensor's own noise in normal operation (0.00025: half a step)
    load_sensor:
      full_scale: 12.288       # rad
      resolution: 0.0015       # rad
      bits: 14
      noise: 0.0               # rad rms (0.00075: half a step)
    noise_seed: 0              # seed of both sensors' noise (independent streams)
    faults:                    # injected DSP faults (docs/faults.md); these values: none
      sensor: none             # none | stuck | noise | dropout
      channel: load            # motor | load
      sensor_start: 0.0        # s
      noise: 0.0               # standard deviation, m (motor) or rad (load)
      command_loss: 0.0        # probability that a sample's command is lost (the DAC holds)
      seed: 0
wire_controller:
  ros__parameters:
    law: pd
    controllers_dir: controllers   # the folder next to this file (relative paths: docs/contract.md)
    switch_schedule: ""        # e.g. "1.0:hinf,2.0:smc"
    bumpless_time_constant: 0.02   # s
    sil: ""                    # laws run as their generated C, e.g. "hinf,smc" (docs/codegen.md)
    sil_precision: double      # or float, the TMS320C30's 32 bits
    sil_realization: designed  # or schur, delta
    reference:
      shape: square
      frequency: 0.5           # Hz
      amplitude: 0.5           # rad
      offset: 0.5              # rad

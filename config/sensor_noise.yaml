# The sensors' noise of normal operation: half a sensor step rms on both channels (0.25 mm on
# the 0.5 mm motor potentiometer, 0.75 mrad on the 1.5 mrad output one), seeded by noise_seed:
#   wire-sim run --params config/sensor_noise.yaml ...     (docs/identification.md)
dsp_bridge:
  ros__parameters:
    motor_sensor:
      noise: 0.00025           # m rms
    load_sensor:
      noise: 0.00075           # rad rms
    noise_seed: 0

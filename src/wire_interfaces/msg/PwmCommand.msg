# Power-stage output computed by the DSP for one sampling instant t_k.

# header.stamp: the sample instant t_k this output belongs to.
std_msgs/Header header
# 12-bit DAC code, offset binary: 0..4095, 2048 = zero force.
uint16 dac_counts
# PWM duty cycle of the H-bridge, 0..1.
float64 duty
# SIGN line of the H-bridge: true = positive force.
bool sign
# Seconds after header.stamp at which this output takes effect (ADC + compute + DAC conversion).
float64 delay
# true on a sample tick (a new DAC value written), false while the DAC holds between samples.
bool sampled

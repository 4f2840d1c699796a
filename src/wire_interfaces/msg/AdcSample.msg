# One sample of the two 14-bit ADC channels, taken at one sampling instant t_k.

# header.stamp: the sample instant t_k (simulation time); header.frame_id is unused.
std_msgs/Header header
# 14-bit ADC code of the linear potentiometer on the motor slider, 0..16383.
uint16 motor_counts
# 14-bit ADC code of the rotary potentiometer on the output shaft, 0..16383.
uint16 load_counts

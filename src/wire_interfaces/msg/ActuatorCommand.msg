# Command of the controller to the DSP bridge, answering one measurement.

# header.stamp: the instant of the measurement (AdcSample) this command answers.
std_msgs/Header header
# Normalized actuator command, -1..1; 1 = full positive force (17 N).
float64 command
# Reference output angle, rad.
float64 reference

# Command of the controller to the DSP bridge, answering one measurement.

# header.stamp: the instant of the measurement (AdcSample) this command answers.
std_msgs/Header header
# Normalized actuator command, -1..1; 1 = full positive force (17 N).
float64 command
# Reference output angle, rad.
float64 reference
# Name of the control law that produced this command (its coefficient file's stem).
string law
# Seconds until the next sample: the sample period of that law.
float64 sample_period
# true when the law asked for more than full force and the command was clipped to -1..1.
bool saturated

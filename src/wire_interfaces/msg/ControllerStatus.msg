# Status of the controller, published every status period of simulated time.

# header.stamp: simulated time of the last sample in the period.
std_msgs/Header header
# Active control law (coefficient file stem).
string law
# Samples run since start, and how many of them saturated.
uint64 samples
uint64 saturated_samples
# Wall-clock compute time of the law's update over the period, s (not part of the simulation).
float64 compute_time_mean
float64 compute_time_max
# Per law used since start, in the order first used: samples run, and wall-clock compute time
# of its update per sample (mean and max), s.
string[] laws
uint64[] law_samples
float64[] law_compute_time_mean
float64[] law_compute_time_max

# One replayed wind measurement (a 10-min mean), published once per row of the series.
# Stamp: simulated time at the start of the sample.
std_msgs/Header header

# Row of the series, 0-based. Every row is published exactly once, missing ones included.
uint64 sequence
# Rows in the series.
uint64 total

# False for a missing value: the sample contributes no energy.
bool valid
# Wind speed the sensor reports, what the controller sees [m/s].
float64 measured_speed
# Wind speed at the rotor, what the plant sees [m/s].
float64 true_speed
# Duration of the sample [s].
float64 duration
# Turbulence the plants synthesise at the control period on top of this 10-min mean (dynamic
# method; Kaimal spectrum, IEC 61400-1): intensity sigma/mean (0: none, the paper's method) and
# the seed, so that every plant and the in-process study get the same turbulent wind.
float64 turbulence_intensity
uint64 turbulence_seed

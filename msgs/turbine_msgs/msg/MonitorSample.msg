# The torque monitor's summary of one wind sample, for the energy accountant and for a
# compensating controller in the steady-state method: the estimate after every measurement of
# this sample and the alarms raised during it. Exactly one per row of the series.
std_msgs/Header header

# Wind sample (row of the series), 0-based.
uint64 sequence
# Estimate after the sample, its standard deviation, alarm state (GammaEstimate.LEVEL_*).
float64 gamma_hat
float64 gamma_std
uint8 alarm
# Measurements of this sample that updated the estimate.
uint32 updates
# Alarms raised during the sample: simulated time [s], level, estimate at that time.
float64[] alarm_times
uint8[] alarm_levels
float64[] alarm_gamma_hats

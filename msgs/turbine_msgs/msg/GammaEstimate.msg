# The torque monitor's estimate of the torque deviation factor gamma after one GeneratorState.
# It sees only what a real turbine's controller has: the speed measurement, the torque reference
# it sent and the measured electrical power - never gamma.
std_msgs/Header header

# Alarm levels, as diagnostic_msgs/DiagnosticStatus.
uint8 LEVEL_OK=0
uint8 LEVEL_WARN=1
uint8 LEVEL_ERROR=2
uint8 LEVEL_STALE=3

# The GeneratorState this estimate follows (wind sample and control step).
uint64 sequence
uint32 step

# Estimated gamma and its standard deviation.
float64 gamma_hat
float64 gamma_std
# CUSUM test statistic over the residuals against nominal torque (alarm above the threshold).
float64 statistic
# Alarm state (LEVEL_*): WARN while a deviation is detected, ERROR while it is and the
# compensation is at the converter's limit, STALE before the first usable measurement.
uint8 alarm
# Whether this state updated the estimate (false: held, e.g. in regimes I and IV).
bool updated

# The energy accountant's running total for one turbine.
std_msgs/Header header

# Namespace of the turbine, e.g. /gamma_0_9.
string turbine
float64 gamma
# Samples accounted so far and in the series.
uint64 samples_accounted
uint64 samples_total
# Energy per regime I..IV and in total [Wh], earnings at the tariff [EUR].
float64[4] energy_by_regime
float64 energy
float64 earnings

# What one turbine delivered over one wind sample: the integral of its actual electrical power.
std_msgs/Header header

# Wind sample (row of the series), 0-based; exactly one per row.
uint64 sequence
# Regime of the sample (TorqueCommand.REGIME_*; REGIME_UNKNOWN for a missing sample).
uint8 regime
# False for a missing sample (no energy).
bool valid
# Integral of -omega_M * m_M over the sample [J].
float64 energy
# Duration of the sample [s].
float64 duration
# Torque deviation factor of the plant.
float64 gamma
# Control periods integrated, time skipped by fast-forward [s], and whether the loop had
# settled when the sample ended (dynamic method; zero and true for steady-state).
uint32 control_steps
float64 fast_forwarded
bool settled
# The true torque deviation over the sample: the mean of m_M / m_M,ref over its control periods
# with torque (what the torque monitor estimates; 0 when no torque was asked for).
float64 torque_factor

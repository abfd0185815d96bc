# The generator plant after one control period: what the controller measures and what a user
# monitors. Sign convention: the machine torque is negative while generating.
std_msgs/Header header

# Wind sample this belongs to, and the control step within it (0 = the state the sample starts
# from, before any command).
uint64 sequence
uint32 step

# Whether this state ends a control period under a command (false: a state a sample starts from
# without one: the series' start or the first sample after a missing one, and the steady-state
# method's equilibrium before its command). The period began at the state
# (period_sequence, period_step): the torque monitor pairs this state with the command sent for
# that one.
bool commanded
uint64 period_sequence
uint32 period_step

# Generator speed omega_M [rad/s] as the speed sensor measures it (the controller's input).
float64 generator_speed
# The true generator speed [rad/s] (differs from generator_speed under sensor faults).
float64 true_generator_speed
# Wind speed the controller's anemometer reports for this period [m/s].
float64 measured_wind_speed
# Actual machine torque m_M = gamma * m_M,ref [N m].
float64 machine_torque
# The torque reference in effect during the period that ended here [N m] (the converter's
# setpoint, as a SCADA system logs it; 0 before any command).
float64 torque_setpoint
# Pitch angle beta [deg].
float64 pitch
# Tip-speed ratio lambda and power coefficient c_P at this state.
float64 tip_speed_ratio
float64 power_coefficient
# Electrical power -omega_M * m_M [W].
float64 power
# What the power meter reads [W]: the electrical power with the meter's gain and noise (1 % of
# reading by default). The torque monitor's input.
float64 measured_power

# The generator plant after one control period: what the controller measures and what a user
# monitors. Sign convention: the machine torque is negative while generating.
std_msgs/Header header

# Wind sample this belongs to, and the control step within it (0 = the state the sample starts
# from, before any command).
uint64 sequence
uint32 step

# Generator speed omega_M [rad/s] (the controller's speed measurement).
float64 generator_speed
# Actual machine torque m_M = gamma * m_M,ref [N m].
float64 machine_torque
# Pitch angle beta [deg].
float64 pitch
# Tip-speed ratio lambda and power coefficient c_P at this state.
float64 tip_speed_ratio
float64 power_coefficient
# Electrical power -omega_M * m_M [W].
float64 power

# The regime controller's output for one control period (held until the next one).
std_msgs/Header header

uint8 REGIME_UNKNOWN=0
uint8 REGIME_I=1
uint8 REGIME_II=2
uint8 REGIME_III=3
uint8 REGIME_IV=4

uint8 PITCH_OPTIMAL=0
uint8 PITCH_LIMIT_RATED_SPEED=1
uint8 PITCH_HOLD=2

# Wind sample and control step this command answers (the GeneratorState of the same step).
uint64 sequence
uint32 step

# Regime of the measured wind speed, eqs. (16)-(19).
uint8 regime
# Torque reference m_M,ref [N m], negative while generating.
float64 torque_ref
# What the ideal pitch is asked to do; hold_speed [rad/s] with PITCH_HOLD.
uint8 pitch_mode
float64 hold_speed
# Factor the compensation applied to the regime's torque law (1 / gamma_hat, the reference then
# limited to max_torque_pu * m_M,nom); 1 without compensation. The steady-state method's plant
# finds the settled state of the law it describes.
float64 torque_scale

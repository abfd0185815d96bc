# The bag recorder's acknowledgement to one generator plant: the last of the plant's
# GeneratorState messages that is safely in the bag. While a recorder acknowledges, a plant keeps
# at most `record_window` states ahead of it, so that recording loses nothing (flow control).
std_msgs/Header header

# Namespace of the turbine, e.g. /gamma_0_9.
string turbine
# The last GeneratorState in the bag: wind sample and control step.
uint64 sequence
uint32 step
# GeneratorState messages of this turbine written to the bag so far.
uint64 generator_states
# False in the recorder's last message: it has stopped, the plant need not wait any more.
bool recording

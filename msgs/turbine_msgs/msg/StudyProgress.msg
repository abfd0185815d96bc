# Flow control and completion, from the energy accountant: every turbine has accounted all
# samples with sequence < samples_done. The wind replay keeps at most a window of samples ahead.
std_msgs/Header header

uint64 samples_done
uint64 samples_total
# True once the report is written: every node of the study may stop.
bool complete
# Non-empty: the study failed, and why (the accountant's last word before it stops, e.g. a turbine
# that went silent). Every node then stops with this message; no report is written. While the
# study runs the accountant republishes its progress at least once a second, so that a node that
# hears nothing for `peer_timeout` seconds knows the accountant, its host or the link is gone.
string failure

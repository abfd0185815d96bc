# Flow control and completion, from the energy accountant: every turbine has accounted all
# samples with sequence < samples_done. The wind replay keeps at most a window of samples ahead.
std_msgs/Header header

uint64 samples_done
uint64 samples_total
# True once the report is written: every node of the study may stop.
bool complete

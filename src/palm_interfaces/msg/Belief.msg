# The states the part can be in after step `step` of a plan of `steps_total` steps.
std_msgs/Header header
uint32 step
uint32 steps_total
PalmState[] states

# The planner's chosen route: World cell indices, the next goal first.
std_msgs/Header header
uint32 step
int32[] cells

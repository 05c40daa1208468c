# Where the robot is: its grid cell and metric pose.
std_msgs/Header header
uint32 step
int32 cell                # World cell index
geometry_msgs/Pose pose

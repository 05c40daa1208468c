# A set of controllable lights: where each one stands and how bright it is.
std_msgs/Header header
uint32 config_id          # increases by one with every re-placement; 0 = the initial configuration
uint32 step               # mission step at which this configuration was decided
geometry_msgs/Point[] positions   # metres in the world frame; z unused
float64[] brightness      # one per position, each in [0, 1]

# One validated, calibrated light-intensity measurement at a grid cell.
std_msgs/Header header
uint32 step               # mission step at which it was taken
uint32 config_id          # light configuration active while measuring
int32 cell                # World cell index
float64 value             # total intensity L^u + L^s (sensor units)
float64 variance          # measurement noise variance (sensor units^2)

# What happened in one mission step (for logs, bags and the oracle comparison).
std_msgs/Header header
uint32 step
uint32 config_id          # configuration active at the end of the step
bool reconfigured         # the trigger fired and lights were re-placed this step
float64 log_likelihood    # of the desired map under the belief, before any re-placement
float64 placement_objective      # sum |L^d - L| predicted for the chosen configuration
uint32 placement_evaluations     # objective evaluations spent by the placer (0 if none)
int32 reconfigurations_left      # re-placements the budget still allows (config_id counts
                                 # those made); -1 = unlimited (max_reconfigurations = 0)

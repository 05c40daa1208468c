# The belief over the light field after a step, in free-cell order (see free_cells). The
# covariance rows the planner needs travel apart, in BeliefSnapshot on belief/snapshot.
std_msgs/Header header
uint32 step
uint32 config_id
int32[] free_cells        # World cell index of each entry below
float64[] mean            # of L = L^s + L^u
float64[] std
float64[] mean_unknown    # of L^u
float64[] std_unknown
float64[] mean_configured # of L^s
float64[] std_configured
float64 measurement_variance
float64 log_likelihood_desired   # sum over cells of log N(desired | mean, std)

# What the planner needs from the belief after a step (core.decision.planner.BeliefSnapshot),
# in free-cell order: the mean of L, the diagonal of its covariance, and the covariance rows
# of the free cells within the planning depth of the robot's cell (a search reads no others).
# On a 13x13 map that is most rows; on a 40x40 map about a third, on larger maps fewer.
std_msgs/Header header
uint32 step
uint32 config_id
int32[] free_cells        # World cell index of each free position
float64[] mean            # of L = L^s + L^u
float64[] variance        # diagonal of the covariance of L
int32[] rows              # free positions (ascending) whose covariance rows follow
float64[] covariance      # row-major len(rows) x n_free rows of the posterior covariance of L
float64 measurement_variance

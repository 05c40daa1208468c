"""What the robot believes about the light: the factor-graph belief, the residual-GP
baseline, their parameters, and the replay order of a restarted belief."""

"""What the robot decides: where to measure next (POMCPOW and baselines), when to
re-place the lights (triggers) and where to put them (placers)."""

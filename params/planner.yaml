# Planner constants (lightplace_ros.core.decision.planner.PlannerParams.from_yaml).
# Defaults are the authors' POMCPOW settings (paper: 50 rollouts; their code: the rest).
rollouts: 50              # tree queries (simulations) per plan
depth: 15                 # horizon in moves (the authors used 7 in the field)
discount: 0.95            # per-move discount of the entropy reward
k_action: 10.0            # action progressive widening: new action while |children| <= k N^alpha
alpha_action: 0.1
k_observation: 5.0        # observation widening: new branch while |branches| <= k N^alpha
alpha_observation: 0.06666666666666667  # 1/15
ucb_c: 1.4142135623730951 # sqrt(2), multiplied by the range of returns seen from the node
ttest_p: 0.3              # t-test heuristic: execute further actions while Welch p < this
ttest_min_samples: 2      # a child needs this many returns to be tested

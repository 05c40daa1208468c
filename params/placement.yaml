# Light placement (lightplace_ros/core/decision/placement.py, placement_search.py).
# Objective: the level's placement_objective over free cells, l1 = sum |L^d - (mean L^u + L^s)|
# (paper eq. 1) or l2 = the sum of squares (the RMSE the studies score). Lengths in metres.
# The defaults of PlacementParams equal these values (test/test_placement.py checks it).

# Minimum clearance of every light from obstacles and from the workspace edge (m).
margin: 0.05

# --- "nelder-mead" mode (paper-faithful; scipy adaptive Nelder-Mead over all 3N variables) ---
# Evaluation budget. Large enough that typical level-C cases (60 variables) meet the
# tolerances below instead of stopping on the budget (the authors' code stopped after ~100).
nm_max_evaluations: 40000
# Convergence (both must hold): simplex size in the transformed variables, in radians
# (0.01 rad is at most ~2 cm of position and 0.005 of brightness) ...
nm_xatol: 1.0e-2
# ... and spread of objective values over the simplex, relative to the all-lights-off
# objective sum |r| (tighter, 1e-4, needs ~40-55k evaluations at level C instead of ~30-40k).
nm_fatol_relative: 1.0e-3
# Initial simplex edge in the transformed variables u = (sin z + 1)/2 (0.6 rad ~ 30% of the
# range near the centre; larger steps explored better than 0.3 in trials).
nm_initial_step: 0.6
# Penalty for a light closer than `margin` to an obstacle: an intrusion of one grid spacing
# costs this many times the all-lights-off objective. Lights still too close at the end are
# projected onto the nearest valid point of a 2.5 cm lattice.
nm_obstacle_penalty: 1.0
# Without an active configuration to start from (a mission's step 0), Nelder-Mead runs from
# this many random configurations and keeps the best: from one, First Step scored 276 against
# 234 for the improved placer (level A), a local optimum kept for the whole mission.
nm_cold_starts: 4

# --- "improved" mode (exact brightnesses inside a position search) ---
# Spacing of the candidate-position lattice (offset half a step from the edge; 0.35 = cell centres).
candidate_spacing: 0.35
# Kick-and-repolish restarts from the best layout found (deterministic given the rng).
restarts: 3
# Fraction of the lights a restart moves to random candidates.
kick_fraction: 0.25
# Maximum passes per descent (a pass: every light vs. every candidate; the joint LP runs when
# a pass moves nothing). Also bounds the passes of each refinement step.
max_sweeps: 14
# Off-lattice refinement (pattern search): 8 compass moves per light at each of these step
# lengths (m), repeated at one step until no light improves.
refine_steps: [0.175, 0.0875, 0.04375, 0.02, 0.01]
# A move (or LP re-fit) is accepted only if it lowers the objective by more than this
# fraction of the all-lights-off objective sum |r| (stops endless tiny moves).
min_improvement: 1.0e-5

# --- large maps: a level with light_cutoff (core/light/local_maps.py), e.g. warehouse100 ---
# Each candidate's map is computed on demand there (~2 ms each at 100x100), so the improved
# placer's candidate lattice is coarser (0.7 m: ~2,000 candidates at 100x100 instead of ~8,000)
# and its off-lattice refinement stops at these steps (m).
large_candidate_spacing: 0.7
large_refine_steps: [0.175, 0.0875]
# "nelder-mead" there reads blended lattice maps (local_maps.CutoffLattice: half-cell nodes,
# each computed once, ~2 ms per evaluation at 100x100 instead of ~0.12 s through each moved
# light's own map) and stops after this many evaluations per light and placement (shared by
# the cold starts), not nm_max_evaluations: 1,960 at 100x100 (49 lights), a re-configuration
# of 4-6 s of CPU. The 13x13 levels keep nm_max_evaluations; the price of this budget,
# measured there (levels A, B, C, envs 1-3, seed 0; the rule applied to their transport basis,
# true light re-scored): a re-configuration from the full-budget placement with the true
# unknown light (400 / 600 / 800 evaluations instead of 3k-30k) left an RMSE 1.56-2.30x the
# full budget's (mean 1.90x), a first placement (4 cold starts sharing the budget instead of
# 25k-123k evaluations) 1.13-1.71x (mean 1.43x). In 147 variables (100x100) the bounded
# search stays near its start: the baseline there is about as good as its random first layout.
nm_large_evaluations_per_light: 40

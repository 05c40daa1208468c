# Study regimes: named overrides of a task level (core/light/scenario.py, apply_regime).
# A regime may set unknown_brightness, unknown_count_factor (scales the seeded unknown lights),
# clip_distance (m) and placement_objective (l1 | l2). `lightplace mission --regime NAME`;
# the studies of `lightplace experiment` run every regime in experiments/studies.py.
# Why these two: RESULTS.md, "Regimes".
default: {}          # the level's values: unknown lights at 0.1 brightness, paper counts
dim-unknown:         # unknown light below the desired light in >= 95 % of free cells
  unknown_brightness: 0.02

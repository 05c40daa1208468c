# Belief parameters (lightplace_ros/core/belief/params.py). Units: sensor units (the light
# model's P = 100 at 1 m; cells typically read 10-300, up to ~1000 at the 0.316 m clip), metres.
factor_graph:
  # Std of one sensor reading; the simulator adds N(0, 1.0).
  measurement_sigma: 1.0
  # Analytical factor sigma = relative * |prediction| + floor. The 1-reflection prediction misses
  # higher-order reflections (reflectivity 0.35: the 2nd order adds up to ~0.35 of the 1st
  # order's reflected part), so its error scales with the intensity: 20 % plus a 1-unit floor
  # (one sensor std) so dark cells are not treated as exactly known.
  analytical_relative: 0.2
  analytical_floor: 1.0
  # Link sigma = floor + rate * centre distance (authors: 0.01 + 1.0 * d in their units). At our
  # 0.35 m spacing: 1 + 20 * 0.35 = 8 units between neighbours. An unknown light at 0.1
  # brightness gives 10 units at 1 m and changes by <5 units per cell beyond ~0.7 m; a P = 100
  # light changes 45 units per cell at 1 m, 7 at 2 m. 8 units lets v_u follow such fields while a
  # measurement still informs ~3-4 cells around it (random-walk std after k hops: 8 sqrt(k)).
  link_floor: 1.0
  link_rate: 20.0
  # Links between v_u use their own rate: the simulated unknown light (40-70 lights at 0.1
  # brightness, many close to some cell) differs between neighbouring cells by 65-125 units RMS
  # (levels A-C, 5 environments each), so 1 + 200 * 0.35 = 71 units per link. A tighter link
  # makes the belief confident about light it has not seen, and the Logprob trigger then fires
  # on almost every step.
  unknown_link_rate: 200.0
  # true: v_s links constrain (v_s - prediction) between neighbours, i.e. the analytical model's
  # error is smooth; the inverse-square field itself is not (a constant 8-unit link would flatten
  # the 1000-unit peak next to a light). false: the paper-literal v_s_i - v_s_j = 0.
  link_to_prediction: true
  # Weak prior on every v_u: the Gaussian marginals need a full-rank information matrix; 1e3 is
  # 10x the largest typical intensity, so it never competes with a measurement (sigma 1).
  unknown_prior_mean: 0.0
  unknown_prior_sigma: 1000.0
  # paper: unary previous-configuration factors on v_u (posterior mean, variance) at measured
  # cells. exact: keep the joint v_u information of old configurations (old v_s eliminated).
  mode: paper
  # Up to this many variables (2 per free cell) the belief keeps the dense (2n)^2 joint
  # covariance; beyond, core/belief/sparse_posterior.py gives the same posterior exactly from
  # block factors (nothing n^2): 13x13 to 44x44 stay dense (their results unchanged), 57x57 and
  # up go sparse. The sparse path is cheaper from about 40x40 on (docs/performance.md, large maps).
  dense_limit: 4000
  # On the dense path above this many variables, the means follow each measurement by the exact
  # Kalman step from the kept joint covariance, O(n), instead of a gtsam re-solve (a sparse
  # elimination: ~6 ms at 13x13, ~40 ms at 40x40, the largest per-step cost there). Both are
  # exact (the tests agree to 1e-9); 13x13 (<= 338 variables) and 25x25 (<= 1250) keep gtsam's
  # means, so their results are unchanged; the 40x40 warehouse (~2900) uses the Kalman step.
  kalman_mean_above: 2000

residual_gp:
  # Squared-exponential kernel on cell centres (Euclidean; ignores obstacles, the baseline's
  # known weakness). 0.7 m = two cells, the scale over which unknown-light and model-error fields
  # change appreciably; signal std 20 units = typical unknown light + model error magnitude.
  lengthscale: 0.7
  signal_sigma: 20.0
  # Observation noise std: the sensor's 1.0.
  noise_sigma: 1.0
  # The experiments use the fixed values above (comparable across runs, no optimiser noise);
  # true refits them by maximising the log marginal likelihood after every measurement.
  fit_hyperparameters: false

"""Bench: one placement at level C (20 lights, 16 obstacles) through the real transport basis.

The target is a level-C scenario's desired map minus its true unknown light (what the placer
sees once the belief has learnt L^u), with the 1-reflection transport basis of that world.
Nelder-Mead starts from a seeded random valid configuration, as at a mission's step 0.
Budgets (issue 5): Nelder-Mead <= 2 s, improved <= 1 s.
"""
from __future__ import annotations

import time

import numpy as np

from lightplace_ros.bench import BenchRow, median_time
from lightplace_ros.core.decision.placement import load_placement_params, place_lights
from lightplace_ros.core.light.scenario import make_scenario, prediction_model
from lightplace_ros.core.light.transport import TransportBasis

BUDGETS = {"nelder-mead": 2.0, "improved": 1.0}


def rows(quick: bool) -> list[BenchRow]:
    scenario = make_scenario("C", env_seed=1, run_seed=0)
    world = scenario.world
    start = time.perf_counter()
    basis = TransportBasis.build(prediction_model(world), world.cell_centres[world.free_cells])
    build_seconds = time.perf_counter() - start
    params = load_placement_params()
    n = scenario.level.n_configured_lights
    all_off = float(np.sum(np.abs(scenario.desired - scenario.unknown)))
    out = []
    for mode, budget in BUDGETS.items():
        results = []

        def place():
            results.append(place_lights(world, scenario.desired, scenario.unknown, n, basis,
                                        mode=mode, rng=np.random.default_rng(0), params=params))

        seconds = median_time(place, repeat=1 if quick else 3, warmup=0)
        r = results[-1]
        out.append(BenchRow(
            f"placement {mode}, level C, {n} lights", seconds, budget,
            f"{r.evaluations} evaluations, objective {r.objective:.4g} = "
            f"{100 * r.objective / all_off:.1f}% of all-off, converged={r.converged}; "
            f"basis built once per world in {build_seconds:.1f} s"))
    return out

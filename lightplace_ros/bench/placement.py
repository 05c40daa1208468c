"""Bench: one placement at level C (20 lights, 16 obstacles) through the real transport basis.

The target is a level-C scenario's desired map minus its true unknown light (what the placer
sees once the belief has learnt L^u), with the 1-reflection transport basis of that world.
Nelder-Mead starts from a seeded random valid configuration, as at a mission's step 0.
Budgets (issue 5): Nelder-Mead <= 2 s, improved <= 1 s.

Warehouse40 (issue 17, 40x40, 95 lights): the default placer (improved, the level's L2
objective) from scratch, and a warm re-placement from that configuration with the unknown
estimate changed by a seeded +-20% per cell (what a mission's re-configuration does); budget
5 s each, the basis built once beforehand (its build time: group lighting).
"""
from __future__ import annotations

import time

import numpy as np

from lightplace_ros.bench import BenchRow, median_time
from lightplace_ros.core.decision.placement import load_placement_params, place_lights
from lightplace_ros.core.light.scenario import make_scenario, prediction_model
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.mission import transport_basis

BUDGETS = {"nelder-mead": 2.0, "improved": 1.0}
WAREHOUSE, WAREHOUSE_BUDGET = "warehouse40", 5.0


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
    return out + warehouse_rows()


def warehouse_rows() -> list[BenchRow]:
    """A cold and a warm placement at warehouse40 (module docstring)."""
    scenario = make_scenario(WAREHOUSE, env_seed=1, run_seed=0)
    world, n = scenario.world, scenario.level.n_configured_lights
    basis = transport_basis(scenario)
    objective = scenario.level.placement_objective
    all_off = float(np.sum((scenario.desired - scenario.unknown) ** 2))
    changed = scenario.unknown * np.random.default_rng(5).uniform(0.8, 1.2, scenario.unknown.size)
    out, initial = [], None
    for name, unknown in (("from scratch", scenario.unknown), ("warm, changed L^u", changed)):
        r = place_lights(world, scenario.desired, unknown, n, basis, mode="improved",
                         rng=np.random.default_rng(0), initial=initial, objective=objective)
        initial = r.configuration
        out.append(BenchRow(
            f"placement improved ({objective}), {WAREHOUSE}, {n} lights, {name}", r.seconds,
            WAREHOUSE_BUDGET, f"{r.evaluations} evaluations, objective "
            f"{100 * r.objective / all_off:.1f}% of all-off, converged={r.converged}"))
    return out

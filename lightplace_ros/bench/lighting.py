"""Benchmark rows of the light model and the transport basis (level C world, 20 lights), and
the one-off builds of the warehouse40 level (issue 17): its scenario (5-reflection truth of 379
unknown lights, move graph of 76 boxes) and its transport basis."""
from __future__ import annotations

import time

import numpy as np

from lightplace_ros.bench import BenchRow, median_time
from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.light.scenario import make_scenario, prediction_model, truth_model
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.mission import transport_basis

#: the warehouse-size level of issue 17 (40x40 cells)
WAREHOUSE = "warehouse40"


def _random_configuration(rng: np.random.Generator, world, n: int) -> LightConfiguration:
    x0, y0, x1, y1 = world.bounds
    draw = rng.uniform((x0, y0), (x1, y1), size=(20 * n, 2))
    return LightConfiguration(draw[world.sdf(draw) > 0][:n], rng.uniform(0.0, 1.0, n))


def rows(quick: bool) -> list[BenchRow]:
    scenario = make_scenario("C", 2, 0)
    world = scenario.world
    points = world.cell_centres
    rng = np.random.default_rng(0)
    config = _random_configuration(rng, world, 20)
    repeat = 5 if quick else 21
    out = []
    for name, model, budget in (("1 reflection", prediction_model(world), 5e-3),
                                ("5 reflections", truth_model(world), 50e-3)):
        out.append(BenchRow(f"light model, 20 lights, {name}, 13x13", median_time(
            lambda: model.intensity(config, points), repeat=repeat), budget,
            f"{model.n_rays} rays, {len(world.obstacles)} boxes"))
    free = points[world.free_cells]
    spacing = 0.1 if quick else 0.05
    start = time.perf_counter()
    basis = TransportBasis.build(prediction_model(world), free, lattice_spacing=spacing)
    build = time.perf_counter() - start
    out.append(BenchRow("transport basis build (1 reflection)", build, None,
                        f"{basis.valid.sum()} nodes at {spacing} m x {free.shape[0]} free cells"))
    exact_model = prediction_model(world)
    errors, scale_errors = [], []
    for _ in range(5 if quick else 20):
        c = _random_configuration(rng, world, 20)
        exact, approx = exact_model.intensity(c, free), basis.intensity(c)
        lit = exact > 0.01 * exact.mean()
        errors.append(np.abs(approx - exact)[lit] / exact[lit])
        scale_errors.append(np.abs(approx - exact).max() / exact.mean())
    errors = np.concatenate(errors)
    out.append(BenchRow("one configuration via transport basis, 20 lights", median_time(
        lambda: basis.intensity(config), repeat=10 * repeat), 1e-4,
        f"per-cell rel. error vs exact: mean {errors.mean():.1%}, p99 {np.quantile(errors, 0.99):.0%}, "
        f"max {errors.max():.0%}; max error / mean map {max(scale_errors):.0%}"))
    return out + warehouse_rows()


def warehouse_rows() -> list[BenchRow]:
    """One-off costs of a warehouse40 world: the scenario, and its transport basis (built once
    per world and process: the placement rows reuse it)."""
    start = time.perf_counter()
    scenario = make_scenario(WAREHOUSE, 1, 0)
    scenario_seconds = time.perf_counter() - start
    world = scenario.world
    start = time.perf_counter()
    basis = transport_basis(scenario)
    basis_seconds = time.perf_counter() - start
    step = basis.xs[1] - basis.xs[0]
    return [BenchRow(f"scenario {WAREHOUSE} (truth model, move graph)", scenario_seconds, None,
                     f"{len(world.obstacles)} boxes, {scenario.unknown_lights.n_lights} unknown "
                     f"lights, 5 reflections, {world.free_cells.size} free cells"),
            BenchRow(f"transport basis build, {WAREHOUSE} (1 reflection)", basis_seconds, None,
                     f"{basis.valid.sum()} of {basis.valid.size} nodes at {step:.3f} m x "
                     f"{basis.points.shape[0]} free cells, {basis.maps.nbytes / 2**20:.0f} MB; "
                     "once per world")]

"""Planner benchmark: one plan on a 13x13 world with obstacles and a correlated belief."""
from __future__ import annotations

import numpy as np

from lightplace_ros.bench import BenchRow, median_time
from lightplace_ros.core.decision.planner import make_planner
from lightplace_ros.core.decision.planner_base import BeliefSnapshot, PlannerParams
from lightplace_ros.core.light.world import Box, World


def _case() -> tuple[World, BeliefSnapshot, int]:
    """13x13 grid, 0.35 m spacing, two box obstacles; squared-exponential covariance."""
    world = World(obstacles=(Box(1.4, 1.4, 0.35, 0.35), Box(3.2, 2.8, 0.3, 0.45)))
    x = world.cell_centres[world.free_cells]
    d2 = ((x[:, None] - x[None]) ** 2).sum(-1)
    cov = 4.0 * np.exp(-d2 / (2 * 0.7 ** 2)) + 1e-6 * np.eye(len(x))
    return world, BeliefSnapshot(np.zeros(len(x)), cov, 0.1), int(world.free_cells[0])


def rows(quick: bool) -> list[BenchRow]:
    world, snap, start = _case()
    repeat = 5 if quick else 21
    out = []
    for name, budget in (("pomcpow", 0.05), ("greedy", None), ("random", None)):
        planner = make_planner(name, world, PlannerParams())
        seconds = median_time(lambda: planner.plan(start, snap, np.random.default_rng(0)), repeat)
        if name == "pomcpow":
            lengths = [len(planner.plan(start, snap, np.random.default_rng(s)).cells)
                       for s in range(10)]
            label = "POMCPOW, 50 rollouts, depth 15"
            note = f"actions per plan (t-test, 10 seeds): mean {np.mean(lengths):.1f}, max {max(lengths)}"
        else:
            label, note = f"{name} baseline", "one move per plan"
        out.append(BenchRow(component=f"plan: {label}, {snap.mean.size} free cells",
                            seconds=seconds, budget_seconds=budget, note=note))
    return out

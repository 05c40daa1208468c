"""Baseline planners for comparison with POMCPOW: greedy one-step entropy and a random walk.

Both return one move per plan (the mission loop re-plans after every step), never into a
``blocked`` cell.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from lightplace_ros.core.decision.planner_base import (BeliefSnapshot, Plan, PlannerParams, entropy,
                                                       free_neighbours, start_position)
from lightplace_ros.core.light.world import World


class GreedyPlanner:
    """Move to the neighbour whose belief variance of L is largest (max one-step entropy).

    Ties (within 1e-12 relative) are broken uniformly at random with the passed generator.
    """

    def __init__(self, world: World, params: PlannerParams = PlannerParams(),
                 blocked: Iterable[int] = ()) -> None:
        self.world = world
        self.neighbours = free_neighbours(world, blocked)

    def plan(self, cell: int, snapshot: BeliefSnapshot, rng: np.random.Generator) -> Plan:
        start = start_position(self.world, cell, self.neighbours, snapshot)
        moves = np.array(self.neighbours[start])
        var = snapshot.variance[moves]
        best = np.flatnonzero(var >= var.max() - 1e-12 * max(1.0, abs(var.max())))
        choice = moves[best[int(rng.integers(best.size))]]
        cells = self.world.free_cells[moves]
        return Plan(cells=(int(self.world.free_cells[choice]),),
                    root_cells=tuple(int(c) for c in cells),
                    root_values=tuple(entropy(max(v, 1e-300)) for v in var))


class RandomPlanner:
    """A random walk: a uniformly chosen legal move."""

    def __init__(self, world: World, params: PlannerParams = PlannerParams(),
                 blocked: Iterable[int] = ()) -> None:
        self.world = world
        self.neighbours = free_neighbours(world, blocked)

    def plan(self, cell: int, snapshot: BeliefSnapshot, rng: np.random.Generator) -> Plan:
        start = start_position(self.world, cell, self.neighbours, snapshot)
        moves = self.neighbours[start]
        return Plan(cells=(int(self.world.free_cells[moves[int(rng.integers(len(moves)))]]),))

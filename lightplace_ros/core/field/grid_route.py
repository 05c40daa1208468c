"""Routes over the free grid: how the robot gets from one cell to another without crossing an
obstacle.

The moves are ``World.move_graph``'s (4-neighbours, both cells free, the segment between their
centres clear of every obstacle), the same the planner and the simulator use, so a route is a
chain of one-cell moves a base can drive straight. ``blocked`` cells (found blocked in the
field, e.g. by a bump) are left out as if they were obstacles.
"""
from __future__ import annotations

from collections import deque
from typing import Iterable

import numpy as np

from lightplace_ros.core.light.world import World


class NoRoute(ValueError):
    """No chain of free moves joins the two cells."""


def move_distances(world: World, start: int, blocked: Iterable[int] = ()) -> np.ndarray:
    """(n_cells,) number of moves from ``start`` to every cell over the free grid; -1 where no
    route exists (obstacles, blocked cells, cells walled off)."""
    blocked = set(int(c) for c in blocked)
    distance = np.full(world.n_cells, -1, dtype=int)
    if not world.free_mask[start] or start in blocked:
        return distance
    distance[start] = 0
    frontier = deque([start])
    while frontier:
        cell = frontier.popleft()
        for other in world.move_graph[cell]:
            if distance[other] < 0 and other not in blocked:
                distance[other] = distance[cell] + 1
                frontier.append(other)
    return distance


def grid_path(world: World, start: int, goal: int, blocked: Iterable[int] = ()) -> list[int]:
    """The cells of a shortest route from ``start`` to ``goal`` (both included; ``[start]``
    when they are the same), over free moves avoiding ``blocked``. Among equal routes the one
    whose moves come first in ``MOVES`` order wins, so the route is the same on every run.

    Raises NoRoute when none exists.
    """
    start, goal = int(start), int(goal)
    to_goal = move_distances(world, goal, blocked)
    if to_goal[start] < 0:
        raise NoRoute(f"no route over free cells from cell {start} to cell {goal}")
    path = [start]
    while path[-1] != goal:
        here = path[-1]
        path.append(next(c for c in world.move_graph[here] if to_goal[c] == to_goal[here] - 1))
    return path

"""Routes over the free grid: how the robot gets from one cell to another without crossing an
obstacle.

The moves are ``World.move_graph``'s (4-neighbours, both cells free, the segment between their
centres clear of every obstacle), the same the planner and the simulator use, so a route is a
chain of one-cell moves a base can drive straight. ``blocked`` cells (found blocked in the
field, e.g. by a bump) are left out as if they were obstacles.
"""
from __future__ import annotations

from collections import deque
from typing import Iterable, Sequence

import numpy as np

from lightplace_ros.core.light.world import World


class NoRoute(ValueError):
    """No chain of free moves joins the two cells."""


def move_distances(world: World, start: int, blocked: Iterable[int] = (),
                   until: int | None = None) -> np.ndarray:
    """(n_cells,) number of moves from ``start`` to every cell over the free grid; -1 where no
    route exists (obstacles, blocked cells, cells walled off). With ``until``, the search stops
    once that cell is reached: every cell nearer than it has its distance, farther ones may
    still say -1."""
    blocked = set(int(c) for c in blocked)
    distance = np.full(world.n_cells, -1, dtype=int)
    if not world.free_mask[start] or start in blocked:
        return distance
    distance[start] = 0
    frontier = deque([start])
    while frontier:
        cell = frontier.popleft()
        if cell == until:
            break
        for other in world.move_graph[cell]:
            if distance[other] < 0 and other not in blocked:
                distance[other] = distance[cell] + 1
                frontier.append(other)
    return distance


def distance_matrix(world: World, cells: Sequence[int], blocked: Iterable[int] = (),
                    chunk: int = 256) -> np.ndarray:
    """(len(cells), len(cells)) number of moves between every two of ``cells`` over the free
    grid avoiding ``blocked`` (-1: no route): ``move_distances`` of each cell, read at
    ``cells``, computed by scipy's breadth-first shortest paths ``chunk`` sources at a time
    (the same integers; a 2,800-cell survey at 57x57 takes a second instead of 10 s of Python
    BFS, and no n_cells-wide row is kept)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path
    cells = np.asarray(cells, dtype=int)
    blocked = np.array(sorted({int(c) for c in blocked}), dtype=int)
    graph = world.move_graph
    sources = np.repeat(np.arange(world.n_cells), [len(m) for m in graph])
    targets = np.fromiter((t for m in graph for t in m), dtype=int, count=len(sources))
    keep = ~(np.isin(sources, blocked) | np.isin(targets, blocked))
    adjacency = csr_matrix((np.ones(int(keep.sum())), (sources[keep], targets[keep])),
                           shape=(world.n_cells, world.n_cells))
    out = np.full((len(cells), len(cells)), -1, dtype=np.int32)
    for first in range(0, len(cells), chunk):
        rows = cells[first:first + chunk]
        found = shortest_path(adjacency, method="D", unweighted=True, indices=rows)[:, cells]
        block = out[first:first + chunk]
        reached = np.isfinite(found)
        block[reached] = found[reached].astype(np.int32)
    on_blocked = np.isin(cells, blocked) | ~world.free_mask[cells]
    out[on_blocked, :] = -1        # as move_distances: nothing from a blocked or taken cell
    out[:, on_blocked] = -1
    return out


def grid_path(world: World, start: int, goal: int, blocked: Iterable[int] = ()) -> list[int]:
    """The cells of a shortest route from ``start`` to ``goal`` (both included; ``[start]``
    when they are the same), over free moves avoiding ``blocked``. Among equal routes the one
    whose moves come first in ``MOVES`` order wins, so the route is the same on every run.
    The search from ``goal`` stops once it reaches ``start`` (every cell nearer the goal has
    its distance then): a short leg on a large map costs what its neighbourhood costs.

    Raises NoRoute when none exists.
    """
    start, goal = int(start), int(goal)
    to_goal = move_distances(world, goal, blocked, until=start)
    if to_goal[start] < 0:
        raise NoRoute(f"no route over free cells from cell {start} to cell {goal}")
    path = [start]
    while path[-1] != goal:
        here = path[-1]
        path.append(next(c for c in world.move_graph[here] if to_goal[c] == to_goal[here] - 1))
    return path

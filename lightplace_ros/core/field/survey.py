"""The final survey's route: after the mission the robot visits every free cell it can reach
and measures it, so the light the placed configuration gives can be compared with the desired
map cell by cell (the paper's field figure).

The tour is a nearest-neighbour tour over move distances (number of moves on
``World.move_graph``, ``grid_route.distance_matrix``) from the start cell, improved by 2-opt
segment reversals until none shortens it. On the field level (``make_scenario("field", 1, 0)``,
158 free cells, start 59) it walks 161 moves against a lower bound of 157 (one move per stop
after the first); the nearest-neighbour tour is already 2-opt optimal there. A serpentine row
order, tried instead, walked 193-199 moves (the four row and column directions), 176 after the
same 2-opt: the boxes break the rows into pieces and every piece's end costs a detour. 2-opt
matters on the busier simulated levels (e.g. level C env 0: 177 -> 159 moves).
Planning every cell of a hall (one process, CPU time): warehouse57's 2,793 stops 1.0 s (19 s
with a Python search per stop), warehouse100's 8,200 stops 12 s and 382 MiB (the stops x stops
distances, int32); a budget of 30 on either well under a second.

Each leg between stops is ``grid_route.grid_path``'s shortest route, so the route never enters
an obstacle or a ``blocked`` cell. Same input, same tour: ties go to the lower cell index.

A stop whose goal failed for a passing reason (``worth_retrying``: no pose for a while, a
timeout, a pose jump, a rejected goal; not an obstacle, a bump or a cliff, which would stop it
again) is tried once more at the end of the tour.

A survey at scale measures fewer cells (``survey_cells``): ``stride`` k keeps every k-th
column and row (counted from the grid's corner cell 0), ``budget`` N at most N cells spread
over the rest, a stratified sample: the cells are split in two along their longer extent, each
part again, into N parts of about equal size, and each part gives the cell nearest its centroid
(ties to the lower cell index). Neither depends on where the survey starts, so two runs of one
room are measured on the same cells. The start cell is a stop only when chosen; the cells left
out are the route's ``skipped``. On the field level a budget of 4 (6) walks 24-27 (33-34) moves
from the mission start cells of seeds 0-2, against 161 for every cell.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from lightplace_ros.core.field import goal_reasons
from lightplace_ros.core.field.grid_route import (NoRoute, distance_matrix, grid_path,
                                                  move_distances)
from lightplace_ros.core.light.world import World


def worth_retrying(reason: int) -> bool:
    """Whether a survey stop whose goal failed with the result's ``reason`` code may be
    reached later (the failure passes: a pose gap, a timeout, a jump, a rejected goal; not an
    obstacle, a safety stop, a cell blocked or not free, no route): decided on the code
    (``core.field.goal_reasons``), not on the message."""
    return goal_reasons.worth_retrying(reason)


@dataclass(frozen=True)
class SurveyRoute:
    """Where the survey goes. ``stops``: the cells to measure, in visiting order, the start
    cell first; ``path``: every cell walked through, stop to stop (both ends included);
    ``unreachable``: the free cells left out (blocked, or with no route from the start);
    ``skipped``: the reachable free cells a budget or a stride left out (``survey_cells``)."""

    start_cell: int
    stops: tuple[int, ...]
    path: tuple[int, ...]
    unreachable: tuple[int, ...]
    spacing: float
    skipped: tuple[int, ...] = ()
    budget: int = 0       # at most this many stops (0: no budget)
    stride: int = 1       # every stride-th column and row

    @property
    def moves(self) -> int:
        return len(self.path) - 1

    @property
    def length_m(self) -> float:
        return self.moves * self.spacing


def survey_cells(world: World, cells: Iterable[int], budget: int = 0,
                 stride: int = 1) -> tuple[int, ...]:
    """Which of ``cells`` a survey at scale measures, in increasing order: those on every
    ``stride``-th column and row (from cell 0), then at most ``budget`` of them (0: all),
    spread as a stratified sample (module docstring). Same input, same cells."""
    if int(budget) < 0 or int(stride) < 1:
        raise ValueError(f"survey budget must be >= 0 and stride >= 1, got {budget}, {stride}")
    cells = np.array(sorted({int(c) for c in cells}), dtype=int)
    col, row = cells % world.nx, cells // world.nx
    cells = cells[(col % stride == 0) & (row % stride == 0)]
    if not budget or budget >= len(cells):
        return tuple(int(c) for c in cells)
    return tuple(sorted(_stratified(world.cell_centres, cells, int(budget))))


def _stratified(centres: np.ndarray, cells: np.ndarray, n: int) -> list[int]:
    """``n`` of ``cells``: split them in two along their longer extent (in proportion to the
    picks each side gets), recursively, and take in each of the ``n`` parts the cell nearest its
    centroid."""
    xy = centres[cells]
    if n == 1:
        return [int(cells[np.argmin(np.linalg.norm(xy - xy.mean(axis=0), axis=1))])]
    axis = int(np.ptp(xy[:, 1]) > np.ptp(xy[:, 0]))
    order = np.lexsort((cells, xy[:, axis]))        # along the axis, ties to the lower index
    half = n // 2
    k = int(round(len(cells) * half / n))
    return (_stratified(centres, cells[order[:k]], half)
            + _stratified(centres, cells[order[k:]], n - half))


def survey_route(world: World, start_cell: int, blocked: Iterable[int] = (), budget: int = 0,
                 stride: int = 1) -> SurveyRoute:
    """The survey of every free cell reachable from ``start_cell`` avoiding ``blocked``, or
    with ``budget``/``stride`` of those ``survey_cells`` chooses (the others ``skipped``).

    Raises NoRoute when the start cell itself is blocked, WorldError when it is not free,
    ValueError for a budget below 0 or a stride below 1.
    """
    start = world.require_free_cell(start_cell)
    blocked = frozenset(int(c) for c in blocked)
    if start in blocked:
        raise NoRoute(f"the survey's start cell {start} is blocked")
    reach = move_distances(world, start, blocked)
    reachable = [int(c) for c in world.free_cells if reach[c] >= 0]
    chosen = survey_cells(world, reachable, budget, stride)
    cells = np.array([start] + [c for c in chosen if c != start])
    distances = distance_matrix(world, cells, blocked)
    order = _two_opt(_nearest_neighbour(distances), distances)
    visits = [int(cells[k]) for k in order]     # from the start, chosen or not
    path = [start]
    for a, b in zip(visits, visits[1:]):
        path += grid_path(world, a, b, blocked)[1:]
    stops = tuple(visits if start in chosen else visits[1:])
    unreachable = tuple(int(c) for c in world.free_cells if reach[c] < 0)
    skipped = tuple(sorted(set(reachable) - set(chosen)))
    return SurveyRoute(start_cell=start, stops=stops, path=tuple(path), unreachable=unreachable,
                       spacing=float(world.spacing), skipped=skipped, budget=int(budget),
                       stride=int(stride))


def _nearest_neighbour(distances: np.ndarray) -> np.ndarray:
    """A tour from stop 0 always going on to the nearest stop not yet visited."""
    n = len(distances)
    tour, left = [0], np.ones(n, dtype=bool)
    left[0] = False
    for _ in range(n - 1):
        nearest = int(np.argmin(np.where(left, distances[tour[-1]], np.iinfo(distances.dtype).max)))
        tour.append(nearest)
        left[nearest] = False
    return np.array(tour)


def _two_opt(tour: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """``tour`` (an open path, first stop fixed) with segments reversed while one shortens it:
    for each segment start the best segment end, until a pass changes nothing."""
    tour = tour.copy()
    n = len(tour)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            ends = np.arange(i + 1, n)
            before, first, last = tour[i - 1], tour[i], tour[ends]
            after = tour[np.minimum(ends + 1, n - 1)]
            has_after = ends + 1 < n
            gain = (distances[before, first] - distances[before, last]
                    + np.where(has_after, distances[last, after] - distances[first, after], 0))
            best = int(np.argmax(gain))
            if gain[best] > 0:
                tour[i:ends[best] + 1] = tour[i:ends[best] + 1][::-1]
                improved = True
    return tour

"""The final survey's route: after the mission the robot visits every free cell it can reach
and measures it, so the light the placed configuration gives can be compared with the desired
map cell by cell (the paper's field figure).

The tour is a nearest-neighbour tour over move distances (number of moves on
``World.move_graph``, ``grid_route.move_distances``) from the start cell, improved by 2-opt
segment reversals until none shortens it. On the field level (``make_scenario("field", 1, 0)``,
158 free cells, start 59) it walks 161 moves against a lower bound of 157 (one move per stop
after the first); the nearest-neighbour tour is already 2-opt optimal there. A serpentine row
order, tried instead, walked 193-199 moves (the four row and column directions), 176 after the
same 2-opt: the boxes break the rows into pieces and every piece's end costs a detour. 2-opt
matters on the busier simulated levels (e.g. level C env 0: 177 -> 159 moves).

Each leg between stops is ``grid_route.grid_path``'s shortest route, so the route never enters
an obstacle or a ``blocked`` cell. Same input, same tour: ties go to the lower cell index.

A stop whose goal failed for a passing reason (``worth_retrying``: no pose for a while, a
timeout, a pose jump, a rejected goal; not an obstacle, a bump or a cliff, which would stop it
again) is tried once more at the end of the tour.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from lightplace_ros.core.field.grid_route import NoRoute, grid_path, move_distances
from lightplace_ros.core.light.world import World


#: how the Turtlebot bridge's failures start when the cell itself cannot be reached: no progress
#: (an obstacle), a safety stop, the cell blocked or not free, no route to it
BLOCKING = ("blocked", "bumper:", "cliff:", "wheel drop:", "cell ", "no route")


def worth_retrying(message: str) -> bool:
    """Whether a survey stop whose goal failed with the bridge's ``message`` may be reached
    later (the failure passes: a pose gap, a timeout, a jump, a rejected goal)."""
    return not message.startswith(BLOCKING)


@dataclass(frozen=True)
class SurveyRoute:
    """Where the survey goes. ``stops``: the cells to measure, in visiting order, the start
    cell first; ``path``: every cell walked through, stop to stop (both ends included);
    ``unreachable``: the free cells left out (blocked, or with no route from the start)."""

    start_cell: int
    stops: tuple[int, ...]
    path: tuple[int, ...]
    unreachable: tuple[int, ...]
    spacing: float

    @property
    def moves(self) -> int:
        return len(self.path) - 1

    @property
    def length_m(self) -> float:
        return self.moves * self.spacing


def survey_route(world: World, start_cell: int, blocked: Iterable[int] = ()) -> SurveyRoute:
    """The survey of every free cell reachable from ``start_cell`` avoiding ``blocked``.

    Raises NoRoute when the start cell itself is blocked, WorldError when it is not free.
    """
    start = world.require_free_cell(start_cell)
    blocked = frozenset(int(c) for c in blocked)
    if start in blocked:
        raise NoRoute(f"the survey's start cell {start} is blocked")
    reach = move_distances(world, start, blocked)
    cells = np.array([start] + [int(c) for c in world.free_cells if reach[c] > 0])
    distances = np.array([move_distances(world, c, blocked)[cells] for c in cells])
    order = _two_opt(_nearest_neighbour(distances), distances)
    stops = tuple(int(cells[k]) for k in order)
    path = [start]
    for a, b in zip(stops, stops[1:]):
        path += grid_path(world, a, b, blocked)[1:]
    unreachable = tuple(int(c) for c in world.free_cells if reach[c] < 0)
    return SurveyRoute(start_cell=start, stops=stops, path=tuple(path), unreachable=unreachable,
                       spacing=float(world.spacing))


def _nearest_neighbour(distances: np.ndarray) -> np.ndarray:
    """A tour from stop 0 always going on to the nearest stop not yet visited."""
    n = len(distances)
    tour, left = [0], np.ones(n, dtype=bool)
    left[0] = False
    for _ in range(n - 1):
        nearest = int(np.argmin(np.where(left, distances[tour[-1]], np.iinfo(int).max)))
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

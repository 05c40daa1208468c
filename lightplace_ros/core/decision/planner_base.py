"""What every planner shares: the belief snapshot it reads, its parameters, the plan it
returns, the entropy reward, and the move graph in free-cell positions.

Below ``planner.py`` (POMCPOW and ``make_planner``) and ``planner_baselines.py`` (greedy and
random), which both build on it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Iterable, Protocol

import numpy as np
import yaml

from lightplace_ros.core.light.world import World

_LOG_2PI_E = math.log(2.0 * math.pi * math.e)


class PlannerError(ValueError):
    """A snapshot, cell or parameter the planner cannot use (the message says why)."""


@dataclass(frozen=True)
class BeliefSnapshot:
    """What the planner needs from the belief (free-cell order): the mean of L, the diagonal of
    its covariance, and the covariance rows of the cells the planner may visit.

    ``rows``: the free positions whose covariance rows ``covariance`` holds, ascending; None =
    every row (``covariance`` is then the whole (n, n) matrix). A search from a cell reads only
    the rows within its depth of moves (``planner.reachable_positions``), so a large map sends and
    builds a few hundred rows instead of n. ``covariance`` is either those rows whole
    (len(rows), n) or only their columns at ``rows`` too (len(rows), len(rows)): a search
    measures no other cell, so it reads no other column (``core.mission.snapshot_of`` sends the
    square block on large maps). ``variance``: the diagonal of the covariance of L (n,); None =
    the diagonal of a whole ``covariance``.
    """

    mean: np.ndarray                 # (n_free,)
    covariance: np.ndarray           # (len(rows), n_free), rows of a symmetric PSD matrix
    measurement_variance: float      # sensor noise variance, > 0
    rows: np.ndarray | None = None   # free positions of the covariance rows; None = all
    variance: np.ndarray | None = None   # (n_free,) diagonal of the covariance; None = from it

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=float)
        cov = np.asarray(self.covariance, dtype=float)
        rows = np.arange(mean.size) if self.rows is None else np.asarray(self.rows, dtype=int)
        if mean.ndim != 1 or rows.ndim != 1 or cov.shape not in ((rows.size, mean.size),
                                                                  (rows.size, rows.size)):
            raise PlannerError(f"snapshot needs mean (n,) and covariance rows (rows, n) or "
                               f"(rows, rows), got {mean.shape} and {cov.shape} for "
                               f"{rows.size} rows")
        if rows.size and (rows.min() < 0 or rows.max() >= mean.size or np.any(np.diff(rows) <= 0)):
            raise PlannerError("snapshot rows must be ascending free positions")
        if self.variance is None:
            if self.rows is not None:
                raise PlannerError("a snapshot of some covariance rows needs the variance of every cell")
            variance = np.diag(cov).copy()
        else:
            variance = np.asarray(self.variance, dtype=float)
        if variance.shape != mean.shape:
            raise PlannerError(f"snapshot variance must be ({mean.size},), got {variance.shape}")
        if not self.measurement_variance > 0:
            raise PlannerError(f"measurement_variance must be > 0, got {self.measurement_variance}")
        row_of = np.full(mean.size, -1)
        row_of[rows] = np.arange(rows.size)
        # the column of each free position in ``covariance`` (-1: not there)
        column_of = np.arange(mean.size) if cov.shape[1] == mean.size else row_of
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "variance", variance)
        object.__setattr__(self, "row_of", row_of)
        object.__setattr__(self, "column_of", column_of)
        object.__setattr__(self, "measurement_variance", float(self.measurement_variance))

    def row(self, position: int) -> np.ndarray:
        """The covariance row of free ``position`` (PlannerError if the snapshot lacks it), at
        the columns of ``covariance`` (``column_of``)."""
        index = self.row_of[position]
        if index < 0:
            raise PlannerError(f"the snapshot has no covariance row for free position {position}")
        return self.covariance[index]


@dataclass(frozen=True)
class PlannerParams:
    """Planner constants; defaults are the authors' (see params/planner.yaml)."""

    rollouts: int = 50                  # tree queries per plan
    depth: int = 15                     # planning horizon in moves
    discount: float = 0.95
    k_action: float = 10.0              # action progressive widening
    alpha_action: float = 0.1
    k_observation: float = 5.0          # observation progressive widening
    alpha_observation: float = 1.0 / 15.0
    ucb_c: float = math.sqrt(2.0)       # times the node's observed return range
    ttest_p: float = 0.3                # execute further actions while p < this
    ttest_min_samples: int = 2          # Welch's test needs at least 2 returns per child

    def __post_init__(self) -> None:
        if self.rollouts < 1 or self.depth < 1 or self.ttest_min_samples < 2:
            raise PlannerError("rollouts and depth must be >= 1, ttest_min_samples >= 2")
        if not 0.0 < self.discount <= 1.0:
            raise PlannerError(f"discount must be in (0, 1], got {self.discount}")

    @classmethod
    def from_mapping(cls, values: dict) -> "PlannerParams":
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise PlannerError(f"unknown planner parameters {sorted(unknown)}; known: {sorted(known)}")
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PlannerParams":
        with open(path) as f:
            return cls.from_mapping(yaml.safe_load(f) or {})


@dataclass(frozen=True)
class Plan:
    """Cells to execute next (World cell indices, first is a neighbour of the start) + diagnostics."""

    cells: tuple[int, ...]
    root_cells: tuple[int, ...] = ()      # candidate first moves
    root_visits: tuple[int, ...] = ()     # their visit counts (POMCPOW)
    root_values: tuple[float, ...] = ()   # their Q (POMCPOW) or one-step entropy (greedy)
    root_p_value: float = math.nan        # Welch p best vs second-best at the root (informative)
    p_values: tuple[float, ...] = ()      # Welch p at each node tested below the root, in order


class Planner(Protocol):
    def plan(self, cell: int, snapshot: BeliefSnapshot, rng: np.random.Generator) -> Plan: ...


def entropy(variance: float) -> float:
    """Differential entropy 0.5 ln(2 pi e sigma^2) of a Gaussian with this variance."""
    return 0.5 * (_LOG_2PI_E + math.log(variance))


def free_neighbours(world: World, blocked: Iterable[int] = ()) -> list[tuple[int, ...]]:
    """The move graph in free-cell positions: entry i lists the free positions reachable from i,
    leaving out moves into the ``blocked`` cells (World cell indices)."""
    index = world.free_index
    blocked = {int(c) for c in blocked}
    return [tuple(int(index[c]) for c in world.move_graph[cell] if c not in blocked)
            for cell in world.free_cells]


def start_position(world: World, cell: int, neighbours: list[tuple[int, ...]],
                   snapshot: BeliefSnapshot) -> int:
    """Validate the start cell and snapshot against the world; return the start's free position."""
    world.require_free_cell(cell)
    if snapshot.mean.size != world.free_cells.size:
        raise PlannerError(f"snapshot has {snapshot.mean.size} cells, the world {world.free_cells.size} free cells")
    start = int(world.free_index[cell])
    if not neighbours[start]:
        raise PlannerError(f"cell {cell} has no free neighbour to move to")
    return start

"""Informative path planning on a belief snapshot: POMCPOW, entropy reward, t-test heuristic.

The planner sees only a :class:`BeliefSnapshot` (mean and covariance of L over the free cells,
and the sensor noise variance). Because the posterior covariance after a hypothetical
measurement does not depend on the measured value, a rollout scores its path exactly from the
covariance with rank-1 downdates; the sampled observation value only labels a tree branch.

Generative model (state = robot cell + the cells hypothetically measured so far):
  * an action is a 4-move, named by its destination cell (only ``World.move_graph`` moves,
    none into a cell found blocked in the field: ``blocked``, empty in simulation);
  * arriving at free cell c, its variance is ``var(c) = C[c,c] - sum_j w_j[c]^2`` with
    ``w_j = u_j / sqrt(s_j)`` the scaled updated columns of the earlier hypothetical
    measurements (``s_j = var_j + measurement_variance``): O(n * depth) per rollout step, the
    covariance is never copied;
  * reward = ``0.5 ln(2 pi e var(c))``: the entropy of the belief of L at c (the paper's
    sigma_t, without sensor noise), variance floored at ``1e-12 * max(1, max diag C)``;
  * observation ~ N(mean[c], var(c) + measurement_variance), stored on the new branch.

POMCPOW (Sunberg & Kochenderfer 2018): action progressive widening (new action while
``|children| <= k_a N^alpha_a``, chosen uniformly among untried moves), observation widening
(new branch while ``|branches| <= k_o N^alpha_o``, followed by a random rollout; otherwise an
existing branch is chosen uniformly: every continuous observation is generated once, so the
paper's weights M(hao) are all 1), UCB ``Q + c * range * sqrt(ln N / n)`` where ``range`` is the
spread of the returns seen from that node (UCB1 assumes returns in [0, 1]; entropies are
offset and unbounded, so the bonus is scaled to the node's observed return range).

t-test (Salhotra et al.): the best root action (highest Q) is always executed. Then the plan
descends into that action's most-visited observation branch and appends its best action while a
two-sided Welch's t-test (``scipy.stats.ttest_ind(equal_var=False)``, as the authors' scipy
default) between the return samples of the best and second-best children gives p < threshold.
A node with fewer than two visited children, or either sample smaller than ``ttest_min_samples``,
ends the plan. Exactly tied constant samples count as p = 1.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Iterable, Protocol

import numpy as np
import yaml
from scipy.stats import ttest_ind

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
    the rows within its depth of moves (``reachable_positions``), so a large map sends and
    builds a few hundred rows instead of n. ``variance``: the diagonal of the covariance of L
    (n,); None = the diagonal of a whole ``covariance``.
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
        if mean.ndim != 1 or rows.ndim != 1 or cov.shape != (rows.size, mean.size):
            raise PlannerError(f"snapshot needs mean (n,) and covariance rows (rows, n), got "
                               f"{mean.shape} and {cov.shape} for {rows.size} rows")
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
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "variance", variance)
        object.__setattr__(self, "row_of", row_of)
        object.__setattr__(self, "measurement_variance", float(self.measurement_variance))

    def row(self, position: int) -> np.ndarray:
        """The covariance row of free ``position`` (PlannerError if the snapshot lacks it)."""
        index = self.row_of[position]
        if index < 0:
            raise PlannerError(f"the snapshot has no covariance row for free position {position}")
        return self.covariance[index]


def reachable_positions(world: World, cell: int, depth: int) -> np.ndarray:
    """Free positions within ``depth`` moves of ``cell`` (``World.move_graph``), ascending:
    every cell a plan of that depth from ``cell`` can measure."""
    seen = {int(cell)}
    frontier = seen
    for _ in range(int(depth)):
        frontier = {b for a in frontier for b in world.move_graph[a]} - seen
        seen |= frontier
    return np.sort(world.free_index[np.fromiter(seen, dtype=int)])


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


def welch_p(a, b) -> float:
    """Two-sided Welch's t-test p-value; 1 for (near-)identical constant samples, nan-safe."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    both = np.concatenate([a, b])
    if np.ptp(both) <= 1e-12 * max(1.0, float(np.max(np.abs(both)))):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(ttest_ind(a, b, equal_var=False).pvalue)
    return 1.0 if math.isnan(p) else p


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


class _ActionNode:
    __slots__ = ("move", "visits", "total", "returns", "branches")

    def __init__(self, move: int) -> None:
        self.move = move                      # destination free position
        self.visits = 0
        self.total = 0.0
        self.returns: list[float] = []        # return of every simulation through this node
        self.branches: list[_ObsNode] = []

    @property
    def value(self) -> float:
        return self.total / self.visits


class _ObsNode:
    __slots__ = ("observation", "visits", "untried", "children", "lo", "hi")

    def __init__(self, observation: float, moves: tuple[int, ...]) -> None:
        self.observation = observation        # the sampled value labelling this branch
        self.visits = 0
        self.untried = list(moves)
        self.children: list[_ActionNode] = []
        self.lo = math.inf                    # range of returns seen from here (UCB scale)
        self.hi = -math.inf


class _Search:
    """One POMCPOW search; holds the per-simulation low-rank state (W rows, count k)."""

    def __init__(self, params: PlannerParams, neighbours, snapshot: BeliefSnapshot, rng) -> None:
        self.p = params
        self.neighbours = neighbours
        self.row = snapshot.row
        self.diag = snapshot.variance.copy()
        self.mean = snapshot.mean
        self.noise = snapshot.measurement_variance
        self.floor = 1e-12 * max(1.0, float(self.diag.max()))
        self.rng = rng
        self.w = np.empty((params.depth, self.diag.size))
        self.k = 0

    def measure(self, c: int) -> float:
        """Variance of L at c given this simulation's earlier measurements; then measure c."""
        k = self.k
        if k:
            wc = self.w[:k, c]
            var = max(self.diag[c] - float(wc @ wc), self.floor)
            self.w[k] = (self.row(c) - wc @ self.w[:k]) / math.sqrt(var + self.noise)
        else:
            var = max(self.diag[c], self.floor)
            self.w[0] = self.row(c) / math.sqrt(var + self.noise)
        self.k = k + 1
        return var

    def rollout(self, c: int, depth: int) -> float:
        total, scale = 0.0, 1.0
        rng, neighbours = self.rng, self.neighbours
        for _ in range(depth):
            moves = neighbours[c]
            c = moves[int(rng.random() * len(moves))]
            total += scale * entropy(self.measure(c))
            scale *= self.p.discount
        return total

    def select(self, node: _ObsNode) -> _ActionNode:
        p = self.p
        if node.untried and len(node.children) <= p.k_action * node.visits ** p.alpha_action:
            move = node.untried.pop(int(self.rng.random() * len(node.untried)))
            node.children.append(_ActionNode(move))
        for child in node.children:
            if child.visits == 0:
                return child
        bonus = p.ucb_c * (node.hi - node.lo) * math.sqrt(math.log(node.visits))
        return max(node.children, key=lambda a: a.value + bonus / math.sqrt(a.visits))

    def simulate(self, node: _ObsNode, depth: int) -> float:
        p = self.p
        action = self.select(node)
        var = self.measure(action.move)
        reward = entropy(var)
        if len(action.branches) <= p.k_observation * action.visits ** p.alpha_observation:
            obs = self.mean[action.move] + math.sqrt(var + self.noise) * self.rng.standard_normal()
            action.branches.append(_ObsNode(obs, self.neighbours[action.move]))
            ret = reward + p.discount * self.rollout(action.move, depth - 1)
        else:
            child = action.branches[int(self.rng.random() * len(action.branches))]
            ret = reward + (p.discount * self.simulate(child, depth - 1) if depth > 1 else 0.0)
        node.visits += 1
        node.lo, node.hi = min(node.lo, ret), max(node.hi, ret)
        action.visits += 1
        action.total += ret
        action.returns.append(ret)
        return ret

    def run(self, start: int) -> _ObsNode:
        root = _ObsNode(math.nan, self.neighbours[start])
        for _ in range(self.p.rollouts):
            self.k = 0
            self.simulate(root, self.p.depth)
        return root


def _ranked(node: _ObsNode) -> list[_ActionNode]:
    return sorted((a for a in node.children if a.visits), key=lambda a: -a.value)


def _test(node: _ObsNode, min_samples: int) -> float:
    """Welch p between the best and second-best child, nan when not testable."""
    ranked = _ranked(node)
    if len(ranked) < 2 or min(len(ranked[0].returns), len(ranked[1].returns)) < min_samples:
        return math.nan
    return welch_p(ranked[0].returns, ranked[1].returns)


class PomcpowPlanner:
    """POMCPOW over the 4 moves with the entropy reward and the t-test multi-action heuristic;
    no move enters a ``blocked`` cell."""

    def __init__(self, world: World, params: PlannerParams = PlannerParams(),
                 blocked: Iterable[int] = ()) -> None:
        self.world = world
        self.params = params
        self.neighbours = free_neighbours(world, blocked)

    def plan(self, cell: int, snapshot: BeliefSnapshot, rng: np.random.Generator) -> Plan:
        start = start_position(self.world, cell, self.neighbours, snapshot)
        root = _Search(self.params, self.neighbours, snapshot, rng).run(start)
        path = [_ranked(root)[0]]
        p_values = []
        while path[-1].branches:
            branch = max(path[-1].branches, key=lambda o: o.visits)
            p = _test(branch, self.params.ttest_min_samples)
            if math.isnan(p):
                break
            p_values.append(p)
            if not p < self.params.ttest_p:
                break
            path.append(_ranked(branch)[0])
        free = self.world.free_cells
        return Plan(
            cells=tuple(int(free[a.move]) for a in path),
            root_cells=tuple(int(free[a.move]) for a in root.children),
            root_visits=tuple(a.visits for a in root.children),
            root_values=tuple(a.value if a.visits else math.nan for a in root.children),
            root_p_value=_test(root, self.params.ttest_min_samples),
            p_values=tuple(p_values),
        )


def make_planner(name: str, world: World, params: PlannerParams = PlannerParams(),
                 blocked: Iterable[int] = ()) -> Planner:
    """'pomcpow' (the paper's), 'greedy' (max one-step entropy) or 'random' (random walk),
    never moving into a ``blocked`` cell."""
    from lightplace_ros.core.decision.planner_baselines import GreedyPlanner, RandomPlanner
    planners = {"pomcpow": PomcpowPlanner, "greedy": GreedyPlanner, "random": RandomPlanner}
    if name not in planners:
        raise PlannerError(f"unknown planner {name!r}; choose one of {sorted(planners)}")
    return planners[name](world, params, blocked)

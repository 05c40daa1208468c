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
from typing import Iterable

import numpy as np

from lightplace_ros.core.decision.planner_base import (BeliefSnapshot, Plan, Planner, PlannerError,
                                                       PlannerParams, entropy, free_neighbours,
                                                       start_position)
from lightplace_ros.core.decision.planner_baselines import GreedyPlanner, RandomPlanner
from lightplace_ros.core.light.world import World


def reachable_positions(world: World, cell: int, depth: int) -> np.ndarray:
    """Free positions within ``depth`` moves of ``cell`` (``World.move_graph``), ascending:
    every cell a plan of that depth from ``cell`` can measure."""
    seen = {int(cell)}
    frontier = seen
    for _ in range(int(depth)):
        frontier = {b for a in frontier for b in world.move_graph[a]} - seen
        seen |= frontier
    return np.sort(world.free_index[np.fromiter(seen, dtype=int)])


def welch_p(a, b) -> float:
    """Two-sided Welch's t-test p-value; 1 for (near-)identical constant samples, nan-safe."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    both = np.concatenate([a, b])
    if np.ptp(both) <= 1e-12 * max(1.0, float(np.max(np.abs(both)))):
        return 1.0
    from scipy.stats import ttest_ind   # here: scipy.stats costs 0.8 s of every importer's start
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(ttest_ind(a, b, equal_var=False).pvalue)
    return 1.0 if math.isnan(p) else p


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
        self.column = snapshot.column_of      # W's columns are the snapshot's covariance columns
        self.w = np.empty((params.depth, snapshot.covariance.shape[1]))
        self.k = 0

    def measure(self, c: int) -> float:
        """Variance of L at c given this simulation's earlier measurements; then measure c."""
        k = self.k
        if k:
            wc = self.w[:k, self.column[c]]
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
    planners = {"pomcpow": PomcpowPlanner, "greedy": GreedyPlanner, "random": RandomPlanner}
    if name not in planners:
        raise PlannerError(f"unknown planner {name!r}; choose one of {sorted(planners)}")
    return planners[name](world, params, blocked)

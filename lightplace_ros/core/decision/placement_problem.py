"""The placement problem of paper eq. (1), as cheap vectorised pieces the optimisers share.

With the target ``r = L^d - mean(L^u)`` (free-cell order) and the unit maps ``M`` (row i: the
light at every free cell from light i at full brightness), the objective is

    J(p, b) = sum_x | r_x - (b @ M(p))_x |          ("l1", paper eq. 1), or
    J(p, b) = sum_x ( r_x - (b @ M(p))_x )^2        ("l2": the RMSE the studies score, squared
                                                    and times the number of cells),

subject to every light inside the workspace and outside every obstacle, and b in [0, 1], or, for
lights that cannot be dimmed (``fixed_brightness``), every b equal to that brightness. Here a
position is *valid* when it keeps ``margin`` metres from every obstacle and from the workspace
edge, so a valid position stays valid under the float round-off of messages and YAML.

Two exact sub-problems make the improved placer work:
- ``optimal_brightness``: for fixed positions, the best brightnesses are the bounded fit
  ``min_b J, 0 <= b <= 1``: in L1 a linear program that HiGHS solves exactly, in L2 a bounded
  least-squares problem (scipy's BVLS, exact).
- ``best_single_light``: moving one light while the others stay put, the best brightness at a
  candidate position with map m (e = what the other lights leave unexplained) is in L1
  ``argmin_b sum_x m_x |e_x / m_x - b|``: the weighted median of e/m with weights m, clipped to
  [0, 1] (convex, piecewise linear in b); in L2 the projection ``<e, m> / <m, m>`` clipped to
  [0, 1] (convex quadratic in b). Vectorised over all candidates.
At a fixed brightness both are trivial: b is given, only the error at each candidate remains.
"""
from __future__ import annotations

from functools import cached_property
from typing import Protocol

import numpy as np

from lightplace_ros.core.light.world import Box, Circle, World


class UnitMapProvider(Protocol):
    """Anything that gives the light at every free cell from unit-brightness lights."""

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        """(N, 2) light positions -> (N, n_free) intensities at the free cells (brightness 1)."""


class PlacementError(ValueError):
    """Placement inputs that cannot be optimised (the message says which and why)."""


NORMS = ("l1", "l2")


def residual_cost(residual: np.ndarray, norm: str, axis=None):
    """J of a residual (or of rows of residuals with ``axis``): sum |r| or sum r^2."""
    return np.sum(np.abs(residual) if norm == "l1" else residual * residual, axis=axis)


class ObstacleClearance:
    """Vectorised ``World.sdf``: boxes and circles stacked into arrays (~20x faster for 16)."""

    def __init__(self, world: World):
        boxes = [o for o in world.obstacles if isinstance(o, Box)]
        circles = [o for o in world.obstacles if isinstance(o, Circle)]
        self._others = [o for o in world.obstacles if not isinstance(o, (Box, Circle))]
        self._box_c = np.array([(b.cx, b.cy) for b in boxes]).reshape(-1, 2)
        self._box_h = np.array([(b.half_w, b.half_h) for b in boxes]).reshape(-1, 2)
        self._circ_c = np.array([(c.cx, c.cy) for c in circles]).reshape(-1, 2)
        self._circ_r = np.array([c.radius for c in circles])

    #: chunk of points evaluated at once (bounds the (P, obstacles, 2) temporaries)
    CHUNK = 1 << 15

    def __call__(self, points: np.ndarray, limit: float | None = None) -> np.ndarray:
        """(P, 2) points -> (P,) signed distance to the nearest obstacle (inf if none).

        With ``limit``: the same values, bit for bit, wherever they are <= ``limit``, and some
        value > ``limit`` elsewhere (what ``valid`` and the Nelder-Mead margin table ask);
        only the obstacles whose bounding square grown by ``limit`` holds a point are
        evaluated there, so millions of points (a 2 cm table of a 35 m hall) cost little."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if limit is not None and len(points) > self.CHUNK:
            return self._culled(points, float(limit))
        if len(points) > self.CHUNK:
            return np.concatenate([self(points[i:i + self.CHUNK])
                                   for i in range(0, len(points), self.CHUNK)])
        return self._dense(points)

    def _culled(self, points: np.ndarray, limit: float) -> np.ndarray:
        """``__call__`` with a limit: each obstacle against the points of its bounding square
        grown by the limit (a slab of the points sorted by x, then y). A pair left out has a
        box or disc distance above the limit (the 1e-9 m slack covers the rounding), so the
        minimum over the pairs kept is the exact one wherever it is <= limit."""
        best = np.full(points.shape[0], np.inf)
        order = np.argsort(points[:, 0], kind="stable")
        xs = points[order, 0]
        reach = limit + 1e-9
        squares = [(c, h) for c, h in zip(self._box_c, self._box_h)]
        squares += [(c, np.array([r, r])) for c, r in zip(self._circ_c, self._circ_r)]
        for j, (centre, half) in enumerate(squares):
            lo = np.searchsorted(xs, centre[0] - half[0] - reach, side="left")
            hi = np.searchsorted(xs, centre[0] + half[0] + reach, side="right")
            near = order[lo:hi]
            near = near[np.abs(points[near, 1] - centre[1]) <= half[1] + reach]
            if not near.size:
                continue
            p = points[near]
            if j < len(self._box_c):
                q = np.abs(p[:, None, :] - centre) - half
                value = (np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=-1))
                         + np.minimum(np.max(q, axis=-1), 0.0))[:, 0]
            else:
                value = np.linalg.norm(p[:, None, :] - centre, axis=-1)[:, 0] - half[0]
            best[near] = np.minimum(best[near], value)
        for o in self._others:
            best = np.minimum(best, o.sdf(points))
        return best

    def _dense(self, points: np.ndarray) -> np.ndarray:
        best = np.full(points.shape[0], np.inf)
        if self._box_c.size:
            q = np.abs(points[:, None, :] - self._box_c) - self._box_h
            outside = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=-1))
            inside = np.minimum(np.max(q, axis=-1), 0.0)
            best = np.minimum(best, np.min(outside + inside, axis=1))
        if self._circ_c.size:
            d = np.linalg.norm(points[:, None, :] - self._circ_c, axis=-1) - self._circ_r
            best = np.minimum(best, np.min(d, axis=1))
        for o in self._others:
            best = np.minimum(best, o.sdf(points))
        return best


class PlacementProblem:
    """One instance of eq. (1): world, target residual, unit-map provider, margin and the
    brightness of lights that cannot be dimmed (``None``: dimmable, b in [0, 1])."""

    #: spacing (m) of the fine lattice that invalid positions are projected onto
    PROJECTION_SPACING = 0.025

    def __init__(self, world: World, target: np.ndarray, maps: UnitMapProvider, margin: float,
                 fixed_brightness: float | None = None, norm: str = "l1"):
        if norm not in NORMS:
            raise PlacementError(f"placement objective must be one of {NORMS}, got {norm!r}")
        self.norm = norm
        if fixed_brightness is not None and not 0.0 < fixed_brightness <= 1.0:
            raise PlacementError(f"fixed_brightness must be in (0, 1] (None = dimmable lights), "
                                 f"got {fixed_brightness}")
        self.fixed_brightness = None if fixed_brightness is None else float(fixed_brightness)
        self.world = world
        self.target = target
        self.maps = maps
        self.margin = float(margin)
        x0, y0, x1, y1 = world.bounds
        self.lower = np.array([x0, y0]) + self.margin
        self.upper = np.array([x1, y1]) - self.margin
        if np.any(self.lower >= self.upper):
            raise PlacementError(f"margin {margin} m leaves no room in the workspace")
        self.clearance = ObstacleClearance(world)
        #: the objective with every light off, the scale for tolerances
        self.scale = float(residual_cost(target, norm))

    def cost(self, residual: np.ndarray, axis=None):
        """This problem's J of a residual (rows of residuals with ``axis``)."""
        return residual_cost(residual, self.norm, axis)

    def objective(self, positions: np.ndarray, brightness: np.ndarray) -> float:
        combined = getattr(self.maps, "combined", None)  # TransportBasis: one product, no (N, M) maps
        light = (combined(positions, brightness) if combined is not None
                 else brightness @ self.maps.unit_maps(positions))
        return float(self.cost(self.target - light))

    def objective_function(self, n: int):
        """``objective`` for ``n`` lights as one callable; for a TransportBasis the
        preallocated kernel ``objective_kernel`` (same value to the last bit, much less
        overhead)."""
        kernel = getattr(self.maps, "objective_kernel", None)
        return kernel(self.target, n, self.norm) if kernel is not None else self.objective

    def valid(self, positions: np.ndarray) -> np.ndarray:
        """(P,) True where a position keeps the margin from obstacles and the workspace edge."""
        inside = np.all((positions >= self.lower) & (positions <= self.upper), axis=1)
        return inside & (self.clearance(positions, self.margin) > self.margin)

    def lattice(self, spacing: float) -> np.ndarray:
        """Valid points of a square lattice (offset half a step from the workspace edge)."""
        x0, y0, x1, y1 = self.world.bounds
        xs = np.arange(x0 + spacing / 2, x1, spacing)
        ys = np.arange(y0 + spacing / 2, y1, spacing)
        points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        points = points[self.valid(points)]
        if points.size == 0:
            raise PlacementError(f"no valid light position on a {spacing} m lattice: the "
                                 f"obstacles (plus margin {self.margin} m) cover the workspace")
        return points

    @cached_property
    def fine_lattice(self) -> np.ndarray:
        return self.lattice(self.PROJECTION_SPACING)

    def project(self, positions: np.ndarray) -> np.ndarray:
        """Replace every invalid position by the nearest point of the fine valid lattice."""
        positions = np.array(positions, dtype=float)
        bad = ~self.valid(positions)
        if np.any(bad):
            # one position at a time: no (bad, lattice, 2) temporary (2 M lattice points at
            # 100x100 cells); the same distances and argmin
            for i in np.flatnonzero(bad):
                d = np.linalg.norm(positions[i] - self.fine_lattice, axis=-1)
                positions[i] = self.fine_lattice[np.argmin(d)]
        return positions

    def random_positions(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.fine_lattice[rng.integers(0, len(self.fine_lattice), size=n)]


def optimal_brightness(maps: np.ndarray, target: np.ndarray,
                       norm: str = "l1") -> tuple[np.ndarray, float]:
    """Exact ``argmin_{0<=b<=1} J(target - b @ maps)`` for (N, n) maps: L2 by bounded least
    squares, L1 by one HiGHS LP.

    Solved in dual form, which has N rows instead of the primal's 2n (3x faster here):
    ``min_b max_{|y|<=1} y.(r - M^T b) = max_{|y|<=1, w>=0, w>=My} r.y - sum w``; the optimal
    b are the multipliers of the rows ``My - w <= 0``. Maps and target are scaled by one
    common factor (b is unchanged) to keep HiGHS well conditioned for sensor units in the
    thousands.
    """
    # imported here: scipy.optimize costs 0.3 s of the start of every process importing this
    from scipy.optimize import linprog, lsq_linear
    if norm == "l2":
        b = np.clip(lsq_linear(maps.T, target, bounds=(0.0, 1.0), method="bvls").x, 0.0, 1.0)
        return b, float(residual_cost(target - b @ maps, "l2"))
    n_lights, n_cells = maps.shape
    s = max(float(np.max(np.abs(maps), initial=0.0)), float(np.max(np.abs(target), initial=0.0)))
    s = s if s > 0 else 1.0
    cost = np.concatenate([-target / s, np.ones(n_lights)])
    a_ub = np.hstack([maps / s, -np.eye(n_lights)])
    bounds = [(-1.0, 1.0)] * n_cells + [(0.0, None)] * n_lights
    result = linprog(cost, A_ub=a_ub, b_ub=np.zeros(n_lights), bounds=bounds, method="highs")
    if result.status != 0:
        raise PlacementError(f"brightness LP failed: {result.message}")
    b = np.clip(-result.ineqlin.marginals, 0.0, 1.0)
    return b, float(np.sum(np.abs(target - b @ maps)))


def small_l2_brightness(maps: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """``optimal_brightness`` in L2 through the N x N normal equations: with ``G = M M^T =
    R^T R`` (Cholesky) and ``c = M target``, ``|target - b M|^2 = |R b - R^-T c|^2 + const``,
    so bounded least squares on the N x N system has the same minimiser as on the (n, N) one,
    at a fraction of the cost for n >> N (a large map: 8,200 cells, 49 lights). A singular G
    (a light with an all-zero map, or two lights on one spot) takes ``optimal_brightness``."""
    gram = maps @ maps.T
    try:
        upper = np.linalg.cholesky(gram).T
    except np.linalg.LinAlgError:
        return optimal_brightness(maps, target, "l2")
    rhs = np.linalg.solve(upper.T, maps @ target)
    from scipy.optimize import lsq_linear   # here: as in optimal_brightness
    b = np.clip(lsq_linear(upper, rhs, bounds=(0.0, 1.0), method="bvls").x, 0.0, 1.0)
    return b, float(residual_cost(target - b @ maps, "l2"))


def best_single_light(maps: np.ndarray, unexplained: np.ndarray,
                      fixed_brightness: float | None = None,
                      norm: str = "l1") -> tuple[np.ndarray, np.ndarray]:
    """For each candidate map (C, n): the best brightness in [0, 1] and the resulting error.

    L1: the error ``sum_x |e_x - b m_x|`` is convex piecewise linear in b with kinks at
    e_x / m_x and slopes summing weights m_x, so its minimiser is the weighted median of e/m
    (clipped). L2: ``sum_x (e_x - b m_x)^2`` is minimised by ``<e, m> / <m, m>`` (clipped; a
    dark candidate gets 0). With ``fixed_brightness`` b is that value and only the errors are
    computed.
    """
    if fixed_brightness is not None:
        brightness = np.full(len(maps), float(fixed_brightness))
    elif norm == "l2":
        brightness = _l2_brightness(maps, unexplained, np.einsum("cx,cx->c", maps, maps))[1]
    else:
        lit = maps > 0.0
        weights = np.where(lit, maps, 0.0)
        ratios = np.where(lit, unexplained / np.where(lit, maps, 1.0), 0.0)
        flat = (np.argsort(ratios, axis=1)
                + maps.shape[1] * np.arange(len(maps))[:, None]).ravel()
        sorted_ratios = ratios.ravel()[flat].reshape(maps.shape)
        cumulative = np.cumsum(weights.ravel()[flat].reshape(maps.shape), axis=1)
        median = np.argmax(cumulative >= 0.5 * cumulative[:, -1:], axis=1)
        brightness = np.clip(sorted_ratios[np.arange(len(maps)), median], 0.0, 1.0)
    errors = residual_cost(unexplained - brightness[:, None] * maps, norm, axis=1)
    return brightness, errors


def _l2_brightness(maps: np.ndarray, unexplained: np.ndarray, power: np.ndarray,
                   projection: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``<e, m>`` of every candidate (given, or computed) and its best brightness
    ``<e, m> / <m, m>`` in [0, 1]."""
    projection = maps @ unexplained if projection is None else projection
    return projection, np.clip(projection / np.where(power > 0, power, 1.0), 0.0, 1.0)


def best_candidate(maps: np.ndarray, unexplained: np.ndarray,
                   fixed_brightness: float | None = None, norm: str = "l1",
                   power: np.ndarray | None = None,
                   projection: np.ndarray | None = None) -> tuple[int, float, float]:
    """The candidate ``k = argmin(errors)`` of ``best_single_light``, with its brightness and
    error: the same three values, bit for bit, at a fraction of the cost in L2.

    The direct L2 error of every candidate is a (C, n) temporary (16 MB and ~10 ms for 1433
    candidates at 1433 cells). Instead, the closed form ``|e|^2 - 2 b <e, m> + b^2 |m|^2``
    comes from the products the brightness needs anyway; it and the direct sum both lie
    within n eps (|e| + b |m|)^2 of the exact error (Cauchy-Schwarz bounds the sum of the
    terms' magnitudes), far inside the slack 1e-12 n (|e| + b |m|)^2 used here. So every
    candidate whose direct error can be the smallest has a closed form within the slacks of
    the smallest one; only these (a few) are summed directly, row by row with the arithmetic
    of ``best_single_light``, and the first minimiser among them is ``argmin(errors)``.
    L1 goes through ``best_single_light``. ``power``: ``einsum("cx,cx->c", maps, maps)`` of
    maps that are scored many times (the candidate lattice's), else computed here.
    ``projection``: ``maps @ unexplained`` from elsewhere (rounded differently: the result is
    then the best candidate for those projections, no longer bit-identical to the direct one).
    """
    if norm != "l2":
        brightness, errors = best_single_light(maps, unexplained, fixed_brightness, norm)
        k = int(np.argmin(errors))
        return k, float(brightness[k]), float(errors[k])
    if power is None:
        power = np.einsum("cx,cx->c", maps, maps)
    projection, brightness = _l2_brightness(maps, unexplained, power, projection)
    if fixed_brightness is not None:
        brightness = np.full(len(maps), float(fixed_brightness))
    energy = float(unexplained @ unexplained)
    closed = energy - 2.0 * brightness * projection + brightness * brightness * power
    slack = 1e-12 * unexplained.size * (np.sqrt(energy) + brightness * np.sqrt(power)) ** 2
    shortlist = np.flatnonzero(closed - slack <= np.min(closed + slack))
    errors = residual_cost(unexplained - brightness[shortlist, None] * maps[shortlist], norm,
                           axis=1)
    j = int(np.argmin(errors))
    return int(shortlist[j]), float(brightness[shortlist[j]]), float(errors[j])

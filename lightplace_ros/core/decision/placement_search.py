"""The two optimisers behind ``place_lights``: paper-faithful Nelder-Mead and the improved search.

Nelder-Mead (paper IV-E) runs over all 3N variables at once. Box constraints are enforced by a
smooth bijection ``u = (sin z + 1) / 2`` (positions between the workspace bounds shrunk by the
margin, brightness in [0, 1]); obstacles by a linear penalty on intrusion into the margin (an
intruding light shines from the nearest valid point meanwhile), and any light still too close
at the end is projected onto the nearest valid point of a fine lattice.
``adaptive=True`` (Gao & Han) and an explicit initial simplex make it usable in 60 dimensions;
the evaluation budget is large enough for it to meet its tolerances on typical cases.
At a fixed brightness it runs over the 2N positions only. On a cut-off level (a large map)
``place_lights`` gives it the blended lattice maps of ``local_maps.CutoffLattice`` and a
budget per light (``nm_large_evaluations_per_light``, params/placement.yaml).

The improved search exploits that L^s is linear in brightness:
1. Candidate positions: the valid points of a lattice (default: the grid-cell centres); their
   unit maps are fetched once per call.
2. Block coordinate descent on (p_i, b_i): for one light at a time, with the others fixed, the
   exact best (candidate, brightness) pair is found for every candidate at once
   (``best_single_light``, a weighted median; in L2 ``best_candidate``, the same choice with
   direct errors for a shortlist only). Starting from all lights off, the first sweep is
   a greedy insertion (matching pursuit in L1). Large L2 problems (``GRAM_MIN_ENTRIES``: a
   40x40 grid has 1433 candidates x 1433 cells) take the candidates' projections from their
   Gram matrix and a running product instead of one (C, n) product per light and pass.
3. When a sweep moves no light, the brightnesses of all lights are re-fitted jointly by the
   exact LP (``optimal_brightness``); sweeps repeat until neither moves nor the LP improve.
4. Off-lattice refinement (pattern search): each light tries the 8 compass moves at each of
   the shrinking ``refine_steps``, again with its exact best brightness; at one step, passes
   over all lights (and the joint LP, as in 3) repeat until nothing improves.
5. Restarts (steps 2-3 only): from the greedy start and from the caller's current
   configuration (if given), then ``restarts`` kicks of the best layout (a fraction of its
   lights moved to random candidates with random brightness); the best layout is refined (4).
Every accepted move strictly lowers the objective, so the search terminates; it is a local
search over positions, exact in the brightnesses.
At a fixed brightness every light always shines at it: the greedy start inserts each light at
its best candidate even where that raises the objective (no light may stay off), kicks keep the
brightness, and the joint LP of 3 is skipped (nothing is left to fit).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.decision.placement_problem import (PlacementProblem, best_candidate,
                                                   optimal_brightness, small_l2_brightness)

#: candidate maps (C x n entries) from which the lattice passes run on the Gram matrix of the
#: candidates (L2 only): 1e6 = 8 MB, grids beyond ~30x30 cells; the 13x13 and 25x25 levels
#: keep the direct products, bit for bit (the running projection rounds differently)
GRAM_MIN_ENTRIES = 1_000_000

#: the 8 compass directions of the refinement moves
_COMPASS = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)],
                    dtype=float) / np.array([1, np.sqrt(2), 1, np.sqrt(2), 1, np.sqrt(2), 1,
                                             np.sqrt(2)])[:, None]


@dataclass
class SearchOutcome:
    positions: np.ndarray
    brightness: np.ndarray
    evaluations: int
    converged: bool


# --- Nelder-Mead ---------------------------------------------------------------------------

class _MarginTable:
    """Per 2 cm grid cell: how far it reaches into the obstacle margin, and a valid stand-in.

    Nelder-Mead evaluates many positions inside obstacles. A table lookup gives the penalty in
    microseconds (the exact SDF of 16 obstacles costs tens), and evaluating the light of an
    intruding light at the nearest valid point keeps the objective continuous and avoids the
    slow exact-model fallback a basis may take inside obstacles. Validity of the result is
    checked exactly afterwards.
    """

    SPACING = 0.02

    def __init__(self, problem: PlacementProblem):
        self.lower, upper = problem.lower, problem.upper
        self.shape = np.ceil((upper - self.lower) / self.SPACING).astype(int) + 1
        xs = self.lower[0] + self.SPACING * np.arange(self.shape[0])
        ys = self.lower[1] + self.SPACING * np.arange(self.shape[1])
        points = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        depth = np.maximum(problem.margin - problem.clearance(points, problem.margin), 0.0)
        self.depth = depth.reshape(self.shape)
        stand_in = points.copy()
        inside = depth > 0
        if np.any(inside):
            fine = problem.fine_lattice
            from scipy.spatial import cKDTree   # here: scipy.spatial, with optimize 0.3 s of a start
            stand_in[inside] = fine[cKDTree(fine).query(points[inside])[1]]
        self.stand_in = stand_in.reshape(*self.shape, 2)

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, float]:
        """Points with intruders replaced by their stand-ins, and the summed intrusion depth."""
        # decoded points lie within [lower, upper], so the rounded index is inside the table
        ix, iy = np.rint((points - self.lower) / self.SPACING).astype(int).T
        depth = self.depth[ix, iy]
        if not depth.any():
            return points, 0.0
        return np.where(depth[:, None] > 0, self.stand_in[ix, iy], points), float(depth.sum())


_TABLES: dict = {}


def margin_table(problem: PlacementProblem) -> _MarginTable:
    """The margin table of the problem's world and margin, kept for the next call (the last
    one only): it depends on nothing else, and on a 35 m hall it holds 3 million 2 cm cells
    (~1.7 s of CPU to build, 70 MiB)."""
    key = (problem.world, problem.margin)
    if key not in _TABLES:
        _TABLES.clear()
        _TABLES[key] = _MarginTable(problem)
    return _TABLES[key]


def nelder_mead(problem: PlacementProblem, positions: np.ndarray, brightness: np.ndarray, *,
                max_evaluations: int, xatol: float, fatol_relative: float, initial_step: float,
                obstacle_penalty: float) -> SearchOutcome:
    """Minimise eq. (1) from the given start with scipy's adaptive Nelder-Mead.

    The variables are the positions and, for dimmable lights, the brightnesses (``brightness``
    is their start; at a fixed brightness it is ignored).
    """
    n = len(positions)
    fixed = problem.fixed_brightness
    n_vars = 3 * n if fixed is None else 2 * n
    lo, span = problem.lower, problem.upper - problem.lower
    # an intrusion of one grid spacing costs ``obstacle_penalty`` times the all-lights-off error
    weight = obstacle_penalty * max(problem.scale, 1e-12) / problem.world.spacing

    def decode(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = (np.sin(z) + 1.0) / 2.0
        return lo + span * u[:2 * n].reshape(n, 2), u[2 * n:] if fixed is None else b_buf

    table = margin_table(problem)
    objective = problem.objective_function(n)
    # ``decode`` + ``table.lookup`` into preallocated buffers (same arithmetic, bit for bit)
    u_buf = np.empty(n_vars)
    p_buf = u_buf[:2 * n].reshape(n, 2)
    b_buf = u_buf[2 * n:] if fixed is None else np.full(n, fixed)
    positions_buf = np.empty((n, 2))
    q_buf = np.empty((n, 2))
    iq_buf = np.empty((n, 2), dtype=int)
    cell_buf = np.empty(n, dtype=int)
    depth_buf = np.empty(n)
    cell_stride = np.array([table.shape[1], 1])
    depth_flat = table.depth.reshape(-1)
    stand_in_flat = table.stand_in.reshape(-1, 2)

    def cost(z: np.ndarray) -> float:
        np.sin(z, out=u_buf)
        np.add(u_buf, 1.0, out=u_buf)
        np.divide(u_buf, 2.0, out=u_buf)
        np.multiply(span, p_buf, out=positions_buf)
        np.add(lo, positions_buf, out=positions_buf)
        np.subtract(positions_buf, table.lower, out=q_buf)
        np.divide(q_buf, table.SPACING, out=q_buf)
        np.rint(q_buf, out=q_buf)
        np.copyto(iq_buf, q_buf, casting="unsafe")
        np.dot(iq_buf, cell_stride, out=cell_buf)
        depth_flat.take(cell_buf, out=depth_buf, mode="clip")  # indices are in range
        if not depth_buf.any():
            return objective(positions_buf, b_buf) + weight * 0.0
        p = np.where(depth_buf[:, None] > 0, stand_in_flat[cell_buf], positions_buf)
        return objective(p, b_buf) + weight * float(depth_buf.sum())

    u0 = np.concatenate([((positions - lo) / span).ravel(), brightness if fixed is None else []])
    z0 = np.arcsin(np.clip(2.0 * u0 - 1.0, -1.0, 1.0))
    simplex = np.vstack([z0, z0 + initial_step * np.eye(n_vars)])
    from scipy.optimize import minimize   # here: 0.3 s of every importer's start
    result = minimize(cost, z0, method="Nelder-Mead",
                      options={"maxfev": max_evaluations, "maxiter": max_evaluations,
                               "xatol": xatol, "fatol": fatol_relative * problem.scale,
                               "adaptive": True, "initial_simplex": simplex})
    p, b = decode(result.x)
    return SearchOutcome(problem.project(p), b, int(result.nfev), bool(result.status == 0))


# --- improved search ------------------------------------------------------------------------

class _Layout:
    """A configuration with its unit maps and running total, updated one light at a time."""

    def __init__(self, problem: PlacementProblem, positions: np.ndarray, brightness: np.ndarray,
                 candidate: int = -1):
        self.problem = problem
        self.positions = np.array(positions, dtype=float)
        self.brightness = np.array(brightness, dtype=float)
        self.maps = problem.maps.unit_maps(self.positions)
        #: the candidate-lattice index of each light's position, -1 when off the lattice
        self.candidate = np.full(len(self.positions), candidate)
        self._update()

    def _update(self) -> None:
        self.total = self.brightness @ self.maps
        self.error = float(self.problem.cost(self.problem.target - self.total))

    def copy(self) -> "_Layout":
        twin = object.__new__(_Layout)
        twin.problem = self.problem
        twin.positions, twin.brightness = self.positions.copy(), self.brightness.copy()
        twin.maps, twin.candidate = self.maps.copy(), self.candidate.copy()
        twin._update()
        return twin

    def set_light(self, i: int, position: np.ndarray, unit_map: np.ndarray, brightness: float,
                  candidate: int = -1):
        self.positions[i], self.maps[i], self.brightness[i] = position, unit_map, brightness
        self.candidate[i] = candidate
        self._update()

    def try_move(self, i: int, positions: np.ndarray, maps: np.ndarray, tol: float,
                 power: np.ndarray | None = None, projection: np.ndarray | None = None,
                 lattice: bool = False) -> bool:
        """Move light i to the best of the candidate positions (exact brightness) if it helps;
        ``power``, ``projection``: precomputed for ``best_candidate``; ``lattice``: the
        positions are the candidate lattice (the light's ``candidate`` index is kept)."""
        unexplained = self.problem.target - (self.total - self.brightness[i] * self.maps[i])
        k, brightness, error = best_candidate(maps, unexplained, self.problem.fixed_brightness,
                                              self.problem.norm, power, projection)
        if error >= self.error - tol:
            return False
        self.set_light(i, positions[k], maps[k], brightness, k if lattice else -1)
        return True

    def fit_brightness(self, tol: float) -> bool:
        """Re-fit all brightnesses jointly (exact); keep them if the error drops. On a cut-off
        map (thousands of cells, dozens of lights) L2 is solved on the N x N normal equations
        (``small_l2_brightness``): the same minimiser, rounded differently."""
        if self.problem.norm == "l2" and getattr(self.problem.maps, "cutoff", None) is not None:
            brightness, error = small_l2_brightness(self.maps, self.problem.target)
        else:
            brightness, error = optimal_brightness(self.maps, self.problem.target, self.problem.norm)
        if error >= self.error - tol:
            return False
        self.brightness = brightness
        self._update()
        return True


class _SparseRows:
    """Candidate maps held as a sparse matrix (C, n) (cut-off maps, L2): what the search reads
    of them - a row, some rows (dense), a product with a vector - without the dense C x n
    array (800 MB at 150x150)."""

    def __init__(self, maps) -> None:
        self.maps = maps
        self.shape = maps.shape
        self.size = maps.shape[0] * maps.shape[1]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, k):
        if isinstance(k, (int, np.integer)):
            return self.maps[int(k)].toarray().ravel()
        return self.maps[np.asarray(k)].toarray()

    def __matmul__(self, vector: np.ndarray) -> np.ndarray:
        return self.maps @ vector


class _LazyGram:
    """The Gram matrix of the candidate maps, a column when first asked for: on a cut-off
    map (``core/light/local_maps.py``, thousands of candidates) the full C x C product costs
    tens of seconds, and a search reads the columns of the few hundred candidates its lights
    stand on. ``maps``: the candidate maps as a sparse matrix (C, n)."""

    def __init__(self, maps) -> None:
        self.maps = maps
        #: the maps by cell: column x lists the candidates that light cell x
        self.by_cell = maps.tocsc()
        self.columns: dict[int, np.ndarray] = {}
        self.others: dict[bytes, np.ndarray] = {}

    def _times(self, cells: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``maps @ v`` for a v that is ``values`` at ``cells`` and 0 elsewhere: only the
        candidates that light those cells are read."""
        return self.by_cell[:, cells] @ values

    def off_lattice(self, position: np.ndarray, unit_map: np.ndarray) -> np.ndarray:
        """``maps @ unit_map`` of a light off the lattice, kept per position (a light the
        refinement moved stays there over the passes that do not move it)."""
        key = np.asarray(position, dtype=float).tobytes()
        column = self.others.get(key)
        if column is None:
            cells = np.flatnonzero(unit_map)
            column = self.others[key] = self._times(cells, unit_map[cells])
        return column

    def __getitem__(self, k: int) -> np.ndarray:
        column = self.columns.get(int(k))
        if column is None:
            row = self.maps[int(k)]
            column = self.columns[int(k)] = self._times(row.indices, row.data)
        return column


class ImprovedSearch:
    """Coordinate descent over candidate positions with exact brightnesses, plus restarts."""

    def __init__(self, problem: PlacementProblem, *, candidate_spacing: float, restarts: int,
                 kick_fraction: float, max_sweeps: int, refine_steps: tuple[float, ...],
                 min_improvement: float):
        self.problem = problem
        self.candidates = problem.lattice(candidate_spacing)
        cutoff = getattr(problem.maps, "cutoff", None) is not None
        if cutoff and problem.norm == "l2":    # cut-off maps: the candidates' maps stay sparse
            held = problem.maps.sparse_unit_maps(self.candidates)
            self.candidate_maps = _SparseRows(held)
            self.candidate_power = np.asarray(held.multiply(held).sum(axis=1)).ravel()
        else:
            self.candidate_maps = problem.maps.unit_maps(self.candidates)
            self.candidate_power = np.einsum("cx,cx->c", self.candidate_maps, self.candidate_maps)
        large = self.candidate_maps.size >= GRAM_MIN_ENTRIES and problem.norm == "l2"
        if large and cutoff:
            self.gram = _LazyGram(self.candidate_maps.maps)
        else:
            self.gram = self.candidate_maps @ self.candidate_maps.T if large else None
        self.restarts = restarts
        self.kick_fraction = kick_fraction
        self.max_sweeps = max_sweeps
        self.refine_steps = refine_steps
        self.tol = min_improvement * max(problem.scale, 1e-12)
        self.fixed = problem.fixed_brightness
        self.evaluations = 0

    def run(self, n: int, rng: np.random.Generator, initial: np.ndarray | None = None,
            initial_brightness: np.ndarray | None = None) -> SearchOutcome:
        starts = [self._greedy_start(n)]
        if initial is not None:
            if self.fixed is not None:
                initial_brightness = np.full(n, self.fixed)
            starts.append(_Layout(self.problem, self.problem.project(initial), initial_brightness))
        best, converged = None, False
        for layout in starts:
            done = self._settle(layout, self._lattice_pass)
            if best is None or layout.error < best.error:
                best, converged = layout, done
        n_kick = max(1, int(round(self.kick_fraction * n)))
        for _ in range(self.restarts):
            layout = best.copy()
            for i in rng.choice(n, size=min(n_kick, n), replace=False):
                k = int(rng.integers(len(self.candidates)))
                brightness = rng.uniform() if self.fixed is None else self.fixed
                layout.set_light(i, self.candidates[k], self.candidate_maps[k], brightness, k)
            done = self._settle(layout, self._lattice_pass)
            if layout.error < best.error - self.tol:
                best, converged = layout, done
        for step in self.refine_steps:
            self._settle(best, lambda lay: self._compass_pass(lay, step))
        return SearchOutcome(best.positions, best.brightness, self.evaluations, converged)

    def _greedy_start(self, n: int) -> _Layout:
        """All lights off on the first candidate: for dimmable lights the first sweep is then a
        greedy insertion; at a fixed brightness, where a light cannot stay off, each light is
        inserted here at its best candidate given the ones before, whether that helps or not."""
        layout = _Layout(self.problem, np.repeat(self.candidates[:1], n, axis=0), np.zeros(n), 0)
        if self.fixed is not None:
            # a lazy Gram (cut-off maps): the projections follow the inserted lights' columns
            lazy = isinstance(self.gram, _LazyGram)
            running = self.gram.maps @ (self.problem.target - layout.total) if lazy else None
            for i in range(n):
                layout.try_move(i, self.candidates, self.candidate_maps, -np.inf,
                                self.candidate_power, running, lattice=True)
                if lazy:
                    running = running - layout.brightness[i] * self.gram[layout.candidate[i]]
                self.evaluations += len(self.candidates)
        return layout

    def _settle(self, layout: _Layout, one_pass) -> bool:
        """Repeat passes until none moves a light and the joint LP (dimmable lights only) does
        not help either."""
        for _ in range(self.max_sweeps):
            if one_pass(layout):
                continue
            if self.fixed is not None:
                return True
            self.evaluations += 1
            if not layout.fit_brightness(self.tol):
                return True
        return False

    def _lattice_pass(self, layout: _Layout) -> bool:
        """Try every light at every candidate. With the Gram matrix (large problems), the
        projections <m_c, e> of the candidates on what light i leaves unexplained come from
        a running ``maps @ (target - total)`` (exact at the start of the pass) plus light i's
        Gram column, instead of one (C, n) product per light."""
        moved = False
        # a lazy Gram (cut-off maps) multiplies by the sparse candidate maps, the same products
        product = (self.gram.maps.__matmul__ if isinstance(self.gram, _LazyGram)
                   else self.candidate_maps.__matmul__)
        running = None if self.gram is None else product(self.problem.target - layout.total)
        for i in range(len(layout.positions)):
            projection = None
            if running is not None:
                k = layout.candidate[i]
                column = (self.gram[k] if k >= 0 else
                          self.gram.off_lattice(layout.positions[i], layout.maps[i])
                          if isinstance(self.gram, _LazyGram) else product(layout.maps[i]))
                before = layout.brightness[i]
                projection = running + before * column
            if layout.try_move(i, self.candidates, self.candidate_maps, self.tol,
                               self.candidate_power, projection, lattice=True):
                moved = True
                if running is not None:
                    running -= layout.brightness[i] * self.gram[layout.candidate[i]] - before * column
            self.evaluations += len(self.candidates)
        return moved

    def _compass_pass(self, layout: _Layout, step: float) -> bool:
        moved = False
        for i in range(len(layout.positions)):
            moves = layout.positions[i] + step * _COMPASS
            moves = moves[self.problem.valid(moves)]
            if len(moves):
                moved |= layout.try_move(i, moves, self.problem.maps.unit_maps(moves), self.tol)
                self.evaluations += len(moves)
        return moved

"""The static world: a rectangular workspace, a grid of measurement cells, and obstacles.

Obstacles are signed distance functions (negative inside). Everything here is vectorised
over points so the light model and the belief can query thousands of points at once.

Cell indexing: cell ``k = row * nx + col``; its centre is
``origin + ((col + 0.5) * spacing, (row + 0.5) * spacing)``. ``x`` grows with ``col``,
``y`` with ``row``. The workspace is ``[origin_x, origin_x + nx*spacing] x [origin_y, ...]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: The four grid moves, as (d_col, d_row): right, up, left, down.
MOVES: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))


class WorldError(ValueError):
    """A world, obstacle or point that cannot be used (the message says why)."""


@dataclass(frozen=True)
class Box:
    """Axis-aligned rectangle given by its centre and half extents (metres)."""

    cx: float
    cy: float
    half_w: float
    half_h: float
    reflectivity: float = 0.35

    def __post_init__(self) -> None:
        if not (self.half_w > 0 and self.half_h > 0):
            raise WorldError(f"box half extents must be positive, got {self.half_w}, {self.half_h}")
        if not 0.0 <= self.reflectivity <= 1.0:
            raise WorldError(f"reflectivity must be in [0, 1], got {self.reflectivity}")

    def sdf(self, points: np.ndarray) -> np.ndarray:
        q = np.abs(points - (self.cx, self.cy)) - (self.half_w, self.half_h)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(np.maximum(q[..., 0], q[..., 1]), 0.0)
        return outside + inside

    def segment_hits(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """True where segment a->b touches the closed box (slab test)."""
        d = b - a
        lo = np.array([self.cx - self.half_w, self.cy - self.half_h])
        hi = np.array([self.cx + self.half_w, self.cy + self.half_h])
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (lo - a) * inv
            t2 = (hi - a) * inv
        tmin = np.minimum(t1, t2)
        tmax = np.maximum(t1, t2)
        # Axis-parallel segments: inside the slab means the whole [0,1] range, else never.
        parallel = d == 0.0
        inside_slab = (a >= lo) & (a <= hi)
        tmin = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), tmin)
        tmax = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), tmax)
        enter = np.maximum(np.max(tmin, axis=-1), 0.0)
        leave = np.minimum(np.min(tmax, axis=-1), 1.0)
        return enter <= leave


@dataclass(frozen=True)
class Circle:
    """Disc given by its centre and radius (metres)."""

    cx: float
    cy: float
    radius: float
    reflectivity: float = 0.35

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise WorldError(f"circle radius must be positive, got {self.radius}")
        if not 0.0 <= self.reflectivity <= 1.0:
            raise WorldError(f"reflectivity must be in [0, 1], got {self.reflectivity}")

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - (self.cx, self.cy), axis=-1) - self.radius

    def segment_hits(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """True where segment a->b comes within the radius of the centre."""
        d = b - a
        c = np.array([self.cx, self.cy])
        dd = np.einsum("...i,...i->...", d, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(dd > 0, np.einsum("...i,...i->...", c - a, d) / dd, 0.0)
        closest = a + np.clip(t, 0.0, 1.0)[..., None] * d
        return np.linalg.norm(closest - c, axis=-1) <= self.radius


Obstacle = Box | Circle


@dataclass(frozen=True)
class World:
    """Workspace, measurement grid and obstacles. Immutable; derived arrays are cached."""

    nx: int = 13
    ny: int = 13
    spacing: float = 0.35
    origin: tuple[float, float] = (0.0, 0.0)
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    reflective_walls: bool = False
    wall_reflectivity: float = 0.35

    def __post_init__(self) -> None:
        if int(self.nx) != self.nx or int(self.ny) != self.ny or self.nx < 1 or self.ny < 1:
            raise WorldError(f"grid size must be positive integers, got {self.nx} x {self.ny}")
        if not self.spacing > 0:
            raise WorldError(f"grid spacing must be positive, got {self.spacing}")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    # --- geometry of the workspace -------------------------------------------------------
    @property
    def width(self) -> float:
        return self.nx * self.spacing

    @property
    def height(self) -> float:
        return self.ny * self.spacing

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the workspace."""
        x0, y0 = self.origin
        return x0, y0, x0 + self.width, y0 + self.height

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny

    @cached_property
    def cell_centres(self) -> np.ndarray:
        """(n_cells, 2) centres of all cells, free or not, in cell-index order."""
        cols, rows = np.meshgrid(np.arange(self.nx), np.arange(self.ny))
        xy = np.stack([(cols.ravel() + 0.5) * self.spacing, (rows.ravel() + 0.5) * self.spacing], 1)
        return xy + np.asarray(self.origin)

    def cell_of(self, col: int, row: int) -> int:
        return row * self.nx + col

    def col_row(self, cell: int) -> tuple[int, int]:
        return cell % self.nx, cell // self.nx

    # --- obstacles -------------------------------------------------------------------------
    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance to the nearest obstacle (inf when there are none)."""
        points = np.asarray(points, dtype=float)
        if not self.obstacles:
            return np.full(points.shape[:-1], np.inf)
        return np.min(np.stack([o.sdf(points) for o in self.obstacles]), axis=0)

    def in_workspace(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=float)
        x0, y0, x1, y1 = self.bounds
        return (points[..., 0] >= x0) & (points[..., 0] <= x1) & (points[..., 1] >= y0) & (
            points[..., 1] <= y1)

    def in_obstacle(self, points: np.ndarray) -> np.ndarray:
        """``sdf(points) <= 0``, with the boxes tested at once: a box's SDF is <= 0 exactly
        when every ``|p - c| - h <= 0`` (its outside part is then 0, its inside part <= 0)."""
        points = np.asarray(points, dtype=float)
        centre, half, others = self._box_stack
        inside = np.zeros(points.shape[:-1], dtype=bool)
        if centre.shape[0]:
            q = np.abs(points[..., None, :] - centre) - half
            inside |= np.any(np.all(q <= 0.0, axis=-1), axis=-1)
        for o in others:
            inside |= o.sdf(points) <= 0.0
        return inside

    @cached_property
    def _box_stack(self) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Box centres (B, 2), half extents (B, 2), and the other obstacles."""
        boxes = [o for o in self.obstacles if isinstance(o, Box)]
        centre = np.array([(b.cx, b.cy) for b in boxes], dtype=float).reshape(-1, 2)
        half = np.array([(b.half_w, b.half_h) for b in boxes], dtype=float).reshape(-1, 2)
        return centre, half, tuple(o for o in self.obstacles if not isinstance(o, Box))

    def segment_blocked(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """True where the segment a->b touches any obstacle. a, b: (..., 2)."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        blocked = np.zeros(np.broadcast_shapes(a.shape, b.shape)[:-1], dtype=bool)
        for o in self.obstacles:
            blocked |= o.segment_hits(a, b)
        return blocked

    def line_of_sight(self, a, b) -> bool:
        """True when the straight segment between two points is free of obstacles."""
        return not bool(self.segment_blocked(np.asarray(a, float), np.asarray(b, float)))

    # --- cells and moves -------------------------------------------------------------------
    @cached_property
    def free_mask(self) -> np.ndarray:
        """(n_cells,) True for cells whose centre lies outside every obstacle."""
        return self.sdf(self.cell_centres) > 0.0

    @cached_property
    def free_cells(self) -> np.ndarray:
        """Indices of the free cells, ascending. Beliefs and maps are indexed by position here."""
        return np.flatnonzero(self.free_mask)

    @cached_property
    def free_index(self) -> np.ndarray:
        """(n_cells,) position of each cell in ``free_cells``, -1 for blocked cells."""
        index = np.full(self.n_cells, -1, dtype=int)
        index[self.free_cells] = np.arange(self.free_cells.size)
        return index

    @cached_property
    def move_graph(self) -> tuple[tuple[int, ...], ...]:
        """For each cell, the cells reachable by one of the 4 moves, in ``MOVES`` order.

        A move needs both cells free and the segment between their centres obstacle-free.
        Blocked cells have no moves. Every directed move (a -> b and b -> a apart, as a
        per-move ``line_of_sight`` would test them) goes through one ``segment_blocked`` call,
        which loops over the obstacles and tests all segments at once: the same elementwise
        arithmetic, so the same booleans, at numpy speed (a 40x40 grid with 76 boxes: ~10 ms
        instead of 30 s for 5k single-segment calls).
        """
        cells = np.arange(self.n_cells)
        col, row = cells % self.nx, cells // self.nx
        free = self.free_mask
        targets, reachable = [], []
        for dc, dr in MOVES:
            c, r = col + dc, row + dr
            ok = free & (c >= 0) & (c < self.nx) & (r >= 0) & (r < self.ny)
            other = np.where(ok, r * self.nx + c, 0)
            ok &= free[other]
            moves = np.flatnonzero(ok)
            ok[moves] = ~self.segment_blocked(self.cell_centres[moves],
                                              self.cell_centres[other[moves]])
            targets.append(other.tolist())
            reachable.append(ok.tolist())
        return tuple(tuple(t[cell] for t, ok in zip(targets, reachable) if ok[cell])
                     for cell in range(self.n_cells))

    def require_free_cell(self, cell: int) -> int:
        """Return ``cell`` if it is a free cell index, else raise a clear WorldError."""
        if not (0 <= int(cell) < self.n_cells) or int(cell) != cell:
            raise WorldError(f"cell {cell} is outside the {self.nx}x{self.ny} grid")
        if not self.free_mask[int(cell)]:
            raise WorldError(f"cell {cell} (col, row = {self.col_row(int(cell))}) is inside an obstacle")
        return int(cell)

    def nearest_cell(self, point) -> int:
        """Index of the cell whose centre is nearest to ``point`` (free or not)."""
        d = np.linalg.norm(self.cell_centres - np.asarray(point, float), axis=1)
        return int(np.argmin(d))

    # --- ray casting (used by the light model) -----------------------------------------------
    @cached_property
    def obstacles_clear_of_walls(self) -> bool:
        """True when every obstacle keeps at least 1e-6 m from the workspace walls, so a ray
        inside the workspace meets any obstacle it hits before it meets a wall."""
        x0, y0, x1, y1 = self.bounds
        margin = 1e-6
        for o in self.obstacles:
            hx, hy = (o.half_w, o.half_h) if isinstance(o, Box) else (o.radius, o.radius)
            if not (o.cx - hx >= x0 + margin and o.cx + hx <= x1 - margin
                    and o.cy - hy >= y0 + margin and o.cy + hy <= y1 - margin):
                return False
        return True

    @cached_property
    def _obstacle_arrays(self) -> tuple[np.ndarray, ...]:
        """Boxes as (lo, hi, reflectivity) and circles as (centre, radius, reflectivity) arrays."""
        boxes = [o for o in self.obstacles if isinstance(o, Box)]
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        lo = np.array([(b.cx - b.half_w, b.cy - b.half_h) for b in boxes]).reshape(-1, 2)
        hi = np.array([(b.cx + b.half_w, b.cy + b.half_h) for b in boxes]).reshape(-1, 2)
        centre = np.array([(c.cx, c.cy) for c in circles]).reshape(-1, 2)
        radius = np.array([c.radius for c in circles])
        refl = np.array([o.reflectivity for o in boxes + circles])
        return lo, hi, centre, radius, refl

    @cached_property
    def _box_corners(self) -> tuple[np.ndarray, np.ndarray]:
        """Corners (B, 4, 2) and centres (B, 2) of the boxes, in ``_obstacle_arrays`` order."""
        lo, hi = self._obstacle_arrays[:2]
        corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi,
                            np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)
        return corners, 0.5 * (lo + hi)

    def ray_cast_fans(self, sources: np.ndarray, fan: np.ndarray, dirs: np.ndarray,
                      distances_only: bool = False
                      ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """``ray_cast(sources[fan], dirs)`` for rays that share origins, testing each ray only
        against the boxes inside its origin's angular range.

        A box seen from outside covers an angular interval (its corners' angles, widened by
        1e-9 rad); a ray can only hit it if its angle lies inside. Rays are sorted by angle per
        source and each interval picks its rays by binary search, so only the (ray, box) pairs
        that can hit are run through the same slab arithmetic as ``ray_cast`` (same distances,
        bit for bit; among exactly equal distances the box listed last wins, as there).
        A source inside or within 1e-7 m of a box tests every ray against it. Worlds with
        circles use ``ray_cast``. sources: (S, 2); fan: (K,) source of each ray; dirs: (K, 2).
        ``distances_only``: return (distance, None, None), skipping the normals (the same
        distances; what a line-of-sight test needs).
        """
        sources = np.asarray(sources, dtype=float).reshape(-1, 2)
        fan = np.asarray(fan, dtype=int)
        dirs = np.asarray(dirs, dtype=float)
        lo, hi, centre, radius, refl = self._obstacle_arrays
        k = fan.size
        if radius.size or not lo.shape[0] or k == 0:
            t, normal, reflectivity = self.ray_cast(sources[fan], dirs)
            return (t, None, None) if distances_only else (t, normal, reflectivity)
        n_src, n_box = sources.shape[0], lo.shape[0]
        # angular interval [a0, a0 + width] of each (source, box)
        corners, centres = self._box_corners
        rel_c = corners[None] - sources[:, None, None, :]                       # (S, B, 4, 2)
        mid = centres[None] - sources[:, None, :]                               # (S, B, 2)
        base = np.arctan2(mid[..., 1], mid[..., 0])
        cross = mid[..., None, 0] * rel_c[..., 1] - mid[..., None, 1] * rel_c[..., 0]
        dot = mid[..., None, 0] * rel_c[..., 0] + mid[..., None, 1] * rel_c[..., 1]
        phi = np.arctan2(cross, dot)                                             # (S, B, 4)
        eps = 1e-9
        phi_min = phi.min(axis=2)
        a0 = base + phi_min - eps
        width = phi.max(axis=2) - phi_min + 2 * eps
        near_box = np.all((sources[:, None, :] >= lo[None] - 1e-7)
                          & (sources[:, None, :] <= hi[None] + 1e-7), axis=2)   # (S, B)
        a0 = np.where(near_box, -np.pi, a0)
        width = np.where(near_box, 2 * np.pi, width)
        a0 = np.mod(a0 + np.pi, 2 * np.pi) - np.pi                              # in [-pi, pi)
        # rays sorted by (source, angle), the angles listed twice (+2 pi) for wrap-around
        ang = np.arctan2(dirs[:, 1], dirs[:, 0])
        stride = 16.0
        key = fan * stride + (ang + np.pi)      # source s: keys in [16 s, 16 s + 4 pi] < 16 (s+1)
        # Sorting ``key`` alone groups the rays by source; each source's block of the doubled
        # list is its sorted keys followed by the same keys + 2 pi (all >= its largest key),
        # so the doubled list is scattered into place instead of sorted (same sorted values).
        srt = np.argsort(key, kind="stable")   # runs of sorted angles: timsort is ~10x faster
        key_sorted = key[srt]
        src_sorted = fan[srt]
        per_source = np.bincount(fan, minlength=n_src)
        place = np.arange(k) + (np.cumsum(per_source) - per_source)[src_sorted]
        shifted = place + per_source[src_sorted]
        keys2 = np.empty(2 * k)
        keys2[place] = key_sorted
        keys2[shifted] = key_sorted + 2 * np.pi
        ray2 = np.empty(2 * k, dtype=srt.dtype)
        ray2[place] = srt
        ray2[shifted] = srt
        s_idx = np.repeat(np.arange(n_src), n_box)
        start = s_idx * stride + (a0.ravel() + np.pi)
        i0 = np.searchsorted(keys2, start, side="left")
        i1 = np.searchsorted(keys2, start + width.ravel(), side="right")
        counts = np.maximum(i1 - i0, 0)
        total = int(counts.sum())
        pair_box = np.repeat(np.tile(np.arange(n_box), n_src), counts)
        offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        pair_ray = ray2[np.repeat(i0, counts) + offs]
        # slab test on the candidate pairs only (the arithmetic of ray_cast), per axis on
        # contiguous 1-D arrays; per ray, then gathered per pair (elementwise: same values)
        near_xy, far_xy = [], []
        for axis in (0, 1):
            with np.errstate(divide="ignore"):
                inv_ray = 1.0 / np.where(dirs[:, axis] == 0.0, 1e-300, dirs[:, axis])
            scaled = (sources[fan, axis] * inv_ray)[pair_ray]
            inv = inv_ray[pair_ray]
            t1 = lo[pair_box, axis] * inv - scaled
            t2 = hi[pair_box, axis] * inv - scaled
            near_xy.append(np.minimum(t1, t2))
            far_xy.append(np.maximum(t1, t2))
        near = np.maximum(near_xy[0], near_xy[1])
        far = np.minimum(far_xy[0], far_xy[1])
        miss = (near > far) | (far < 0.0)
        np.maximum(near, 0.0, out=near)
        near[miss] = np.inf
        t = np.full(k, np.inf)
        np.minimum.at(t, pair_ray, near)
        if distances_only:
            return t, None, None
        win = np.flatnonzero((near == t[pair_ray]) & ~miss)
        first = np.full(k, -1)
        np.maximum.at(first, pair_ray[win], pair_box[win])
        normal = np.zeros((k, 2))
        reflectivity = np.zeros(k)
        rows = np.flatnonzero(first >= 0)
        if rows.size:
            # the winning pair of each hit ray: its near_x / near_y decide the face
            best = np.full(k, -1)
            chosen = win[pair_box[win] == first[pair_ray[win]]]
            best[pair_ray[chosen]] = chosen
            sel = best[rows]
            axis = (near_xy[1][sel] > near_xy[0][sel]).astype(int)
            normal[rows, axis] = -np.sign(dirs[rows, axis])
            reflectivity[rows] = refl[first[rows]]
        return t, normal, reflectivity

    def ray_cast(self, origins: np.ndarray, dirs: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First obstacle surface along unit rays: (distance, outward normal, reflectivity).

        The distance is the first root of the SDF along the ray - the point sphere tracing
        converges to - computed in closed form for boxes and discs (exact, one pass). A ray
        that starts inside or on an obstacle hits it at distance 0. No hit: distance inf,
        normal 0, reflectivity 0. origins, dirs: (K, 2).
        """
        origins = np.asarray(origins, dtype=float)
        dirs = np.asarray(dirs, dtype=float)
        lo, hi, centre, radius, refl = self._obstacle_arrays
        k = origins.shape[0]
        rows_of_dist = []  # one (k,) row per obstacle, boxes first
        if lo.shape[0]:
            near_x, near_y, near = _box_slabs(lo, hi, origins, dirs)
            rows_of_dist.append(near)
        if radius.size:
            w = origins[None, :, :] - centre[:, None, :]
            b = np.einsum("cki,ki->ck", w, dirs)
            c = np.einsum("cki,cki->ck", w, w) - radius[:, None] ** 2
            disc = b * b - c
            root = -b - np.sqrt(np.maximum(disc, 0.0))
            hit = (disc >= 0.0) & ((root >= 0.0) | (c <= 0.0))
            rows_of_dist.append(np.where(hit, np.where(c <= 0.0, 0.0, root), np.inf))
        if not rows_of_dist:
            return np.full(k, np.inf), np.zeros((k, 2)), np.zeros(k)
        dist = rows_of_dist[0] if len(rows_of_dist) == 1 else np.concatenate(rows_of_dist)
        t = dist.min(axis=0)
        obstacle = np.zeros(k, dtype=int)  # the last obstacle at the first distance
        for row in range(1, dist.shape[0]):  # argmin along a short axis 0, faster as a loop
            obstacle[dist[row] == t] = row
        normal = np.zeros((k, 2))
        reflectivity = np.zeros(k)
        hit = np.isfinite(t)
        n_box = lo.shape[0]
        on_box = hit & (obstacle < n_box)
        if on_box.any():
            rows = np.flatnonzero(on_box)
            axis = (near_y[obstacle[rows], rows] > near_x[obstacle[rows], rows]).astype(int)
            normal[rows, axis] = -np.sign(dirs[rows, axis])
        on_circle = hit & (obstacle >= n_box)
        if on_circle.any():
            rows = np.flatnonzero(on_circle)
            c_idx = obstacle[rows] - n_box
            surface = origins[rows] + t[rows, None] * dirs[rows]
            normal[rows] = (surface - centre[c_idx]) / radius[c_idx, None]
        reflectivity[hit] = refl[obstacle[hit]]
        return t, normal, reflectivity


def _box_slabs(lo: np.ndarray, hi: np.ndarray, origins: np.ndarray, dirs: np.ndarray):
    """Slab test of K rays against B axis-aligned boxes: (near_x, near_y, distance), each
    (B, K); distance is inf where the ray misses the box and 0 where it starts inside."""
    with np.errstate(divide="ignore"):
        inv = [1.0 / np.where(dirs[:, axis] == 0.0, 1e-300, dirs[:, axis]) for axis in (0, 1)]
    near_xy, far_xy = [], []
    for axis in (0, 1):
        scaled = origins[:, axis] * inv[axis]
        t1 = np.multiply.outer(lo[:, axis], inv[axis])
        t1 -= scaled
        t2 = np.multiply.outer(hi[:, axis], inv[axis])
        t2 -= scaled
        near_xy.append(np.minimum(t1, t2))
        far_xy.append(np.maximum(t1, t2, out=t1))
    near = np.maximum(near_xy[0], near_xy[1])
    far = np.minimum(far_xy[0], far_xy[1], out=far_xy[0])
    miss = near > far
    miss |= far < 0.0
    np.maximum(near, 0.0, out=near)
    np.copyto(near, np.inf, where=miss)
    return near_xy[0], near_xy[1], near

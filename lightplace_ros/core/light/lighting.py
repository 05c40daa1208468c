"""Analytical light model (paper IV-A): rays from each light, specular reflections, 1/d^2.

The intensity at a point x is the sum, over lights i, rays r reaching x and their reflections,
of ``P * b_i * prod(R) / d^2`` where d is the path length from the light along the ray (clipped
below at ``clip_distance``) and R the reflectivities of the obstacles the ray bounced off.

Estimator (why it does not depend on the ray count or on the query points):
* Direct light (0 bounces) is exact: ``P b / d^2`` when the segment light->x is obstacle-free,
  0 otherwise. This is the limit of the ray estimator below as the ray count grows.
* Reflected light: ``n_rays`` rays leave each light at angles ``(j + 1/2) * 2pi/n_rays``; each
  ray owns the angular wedge of width ``2pi/n_rays`` around it. A ray is cast to the first
  obstacle surface (``World.ray_cast``), reflected about the surface normal and cast again, up
  to ``n_reflections`` times. Unfolded, the segment after a bounce is a straight ray from a
  virtual source V (the light mirrored through the faces hit), and its wedge is a cone at V.
  Rays mirrored by the same faces share V and their cones tile the plane like the direct
  wedges, so a point in front of a mirror lies in exactly one cone per virtual source: it
  receives that ray's ``P b prod(R) / |x - V|^2`` if its projection falls on the segment.
  Lookup is by angle from V (one bin per point and virtual source), never by a bounding box,
  so a point's value does not depend on which other points are asked (the pairs that cannot
  be lit are first culled a tile of points at a time, conservatively: ``_wedge_candidates``;
  at 40x40 with 379 lights 5% of the pairs are left to look up). Axis-aligned faces map
  ray directions onto the same angular lattice (n_rays even), which makes the lookup exact for
  boxes; disc reflections are binned by the nearest lattice wedge.
* Workspace walls are open by default (a ray stops there); ``World.reflective_walls`` makes
  them mirrors with ``World.wall_reflectivity``.

Cut-off (large maps, issue 34; the level field ``light_cutoff``): with ``cutoff`` = R metres, a
light's map is the value above at the points within R of it and 0 beyond, computed for nearby
lights at once on the points of their window only (a point's value does not depend on which
other points are asked, see above) and with the obstacles that reach into each light's own
square grown by R only (``_obstacle_model``), and cached per light position and point set (``CACHE_BYTES``). Time and
memory then grow with the lights and the cells and obstacles within R, not with the lights
times all cells (or all racks). The error is light that travelled farther than R: the cells
beyond R (at most P b / R^2 per light and cell from the direct term), and within R the rare
bounces off an obstacle wholly beyond R (each at most R_obstacle P b / R^2);
``lightplace bench --only scaling`` prints it against the exact model. ``cutoff=None`` (every level that does not set it, the
13x13 levels among them) is the exact model, unchanged.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np
from scipy import sparse

from lightplace_ros.core.light.world import Box, World

_PUSH = 1e-9        # move a reflected ray's origin off the surface it left (metres)
_V_RESOLUTION = 1e-7  # virtual sources closer than this are one source (metres)
#: bytes of cut-off light maps a LightModel keeps (least recently used dropped first)
CACHE_BYTES = 256 * 2**20
#: side (m) of the squares whose lights share one window of points (cut-off model)
_WINDOW_TILE = 2.0


class LightingError(ValueError):
    """A light configuration or light model parameter that cannot be used (message says why)."""


@dataclass(frozen=True)
class LightConfiguration:
    """Positions (N, 2) in metres and brightness (N,) in [0, 1] of N omnidirectional lights."""

    positions: np.ndarray
    brightness: np.ndarray

    def __post_init__(self) -> None:
        positions = np.array(self.positions, dtype=float)
        brightness = np.array(self.brightness, dtype=float)
        if positions.size == 0:
            positions = positions.reshape(0, 2)
        if positions.ndim != 2 or positions.shape[1] != 2:
            raise LightingError(f"light positions must have shape (N, 2), got {positions.shape}")
        if brightness.ndim != 1:
            raise LightingError(f"brightness must have shape (N,), got {brightness.shape}")
        if positions.shape[0] != brightness.shape[0]:
            raise LightingError(f"{positions.shape[0]} light positions but {brightness.shape[0]} "
                                "brightness values")
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(brightness))):
            raise LightingError("light positions and brightness must be finite (got NaN or inf)")
        positions.flags.writeable = False
        brightness.flags.writeable = False
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "brightness", brightness)

    @property
    def n_lights(self) -> int:
        return int(self.brightness.shape[0])

    def validate(self, world: World) -> "LightConfiguration":
        """Return self if every light is usable in ``world``, else raise a clear LightingError.
        Lights are numbered from 1 in messages, as the operator prompt shows them."""
        bad = np.flatnonzero((self.brightness < 0.0) | (self.brightness > 1.0))
        if bad.size:
            raise LightingError(f"light {bad[0] + 1} has brightness {self.brightness[bad[0]]:g}, "
                                "outside [0, 1]")
        outside = np.flatnonzero(~world.in_workspace(self.positions))
        if outside.size:
            x0, y0, x1, y1 = world.bounds
            raise LightingError(f"light {outside[0] + 1} at {_xy(self.positions[outside[0]])} is outside "
                                f"the workspace [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]")
        inside = np.flatnonzero(world.in_obstacle(self.positions))
        if inside.size:
            raise LightingError(f"light {inside[0] + 1} at {_xy(self.positions[inside[0]])} is inside "
                                "an obstacle")
        return self


def _xy(point) -> str:
    """A position for messages: (1.234, 5.678) m."""
    return f"({point[0]:.3f}, {point[1]:.3f}) m"


class LightModel:
    """The analytical light model of one world, with ``n_reflections`` specular bounces."""

    def __init__(self, world: World, n_reflections: int = 1, intensity_constant: float = 100.0,
                 clip_distance: float = 0.316, n_rays: int = 256,
                 cutoff: float | None = None) -> None:
        if int(n_reflections) != n_reflections or n_reflections < 0:
            raise LightingError(f"n_reflections must be a non-negative integer, got {n_reflections}")
        if int(n_rays) != n_rays or n_rays < 8 or n_rays % 2:
            raise LightingError(f"n_rays must be an even integer >= 8, got {n_rays}")
        if not (intensity_constant > 0 and clip_distance > 0):
            raise LightingError("intensity_constant and clip_distance must be positive, got "
                                f"{intensity_constant}, {clip_distance}")
        self.world = world
        self.n_reflections = int(n_reflections)
        self.intensity_constant = float(intensity_constant)
        self.clip_distance = float(clip_distance)
        self.n_rays = int(n_rays)
        if cutoff is not None and not cutoff > 0:
            raise LightingError(f"cutoff must be positive (None: no cut-off), got {cutoff}")
        self.cutoff = None if cutoff is None else float(cutoff)
        self._cache: OrderedDict = OrderedDict()
        self._cache_bytes = 0
        angles = (np.arange(self.n_rays) + 0.5) * (2 * np.pi / self.n_rays)
        self._ray_dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def intensity(self, config: LightConfiguration, points: np.ndarray) -> np.ndarray:
        """(M,) light at ``points`` (M, 2) from the configured lights."""
        if self.cutoff is not None:
            return self.sparse_unit_maps(config.positions, points).T @ config.brightness
        return config.brightness @ self.unit_maps(config.positions, points)

    def unit_maps(self, positions: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(N, M): light at each point from each light at brightness 1."""
        if self.cutoff is not None:
            return self.sparse_unit_maps(positions, points).toarray()
        return self.exact_unit_maps(positions, points)

    def sparse_unit_maps(self, positions: np.ndarray, points: np.ndarray) -> sparse.csr_matrix:
        """(N, M) CSR: each light's map at the points within ``cutoff`` of it (the exact values
        there), nothing beyond. Without a cut-off: ``exact_unit_maps`` as a sparse matrix."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if self.cutoff is None:
            return sparse.csr_matrix(self.exact_unit_maps(positions, points))
        points_key = (points.shape[0], hash(points.tobytes()))
        keys = [(points_key, p.tobytes()) for p in positions]
        missing = [i for i, key in enumerate(keys) if key not in self._cache]
        fresh = self._compute_windows(positions[np.unique(missing)], points) if missing else {}
        rows = []
        for key in keys:
            if key in self._cache:
                self._cache.move_to_end(key)
                rows.append(self._cache[key])
            else:
                rows.append(fresh[key[1]])
        for position, entry in fresh.items():
            self._store((points_key, position), entry)
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        indptr[1:] = np.cumsum([r[0].size for r in rows])
        indices = np.concatenate([r[0] for r in rows]) if rows else np.zeros(0, np.int32)
        data = np.concatenate([r[1] for r in rows]) if rows else np.zeros(0)
        return sparse.csr_matrix((data, indices, indptr), shape=(positions.shape[0], points.shape[0]))

    def _compute_windows(self, positions: np.ndarray, points: np.ndarray) -> dict:
        """Cut-off maps of ``positions`` (position bytes -> (point indices, values)), lights of
        one ``_WINDOW_TILE`` square that see the same obstacles (those reaching into the
        light's own square grown by the cut-off) together on the points within their square
        grown by the cut-off. So a light's map is a function of its position alone, whichever
        lights are computed with it (a cache's history does not change a mission)."""
        r = self.cutoff
        out = {}
        tile = np.floor(positions / _WINDOW_TILE).astype(np.int64)
        own = self._reach(positions - r, positions + r)          # (N, obstacles)
        _, group = np.unique(np.hstack([tile, own]), axis=0, return_inverse=True)
        for g in range(int(group.max()) + 1):
            members = np.flatnonzero(group.ravel() == g)
            lo = positions[members].min(axis=0) - r
            hi = positions[members].max(axis=0) + r
            window = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
            model = self._obstacle_model(np.flatnonzero(own[members[0]]))
            maps = (model.exact_unit_maps(positions[members], points[window])
                    if window.size else np.zeros((members.size, 0)))
            for row, i in enumerate(members):
                d = np.hypot(points[window, 0] - positions[i, 0], points[window, 1] - positions[i, 1])
                near = np.flatnonzero(d <= r)
                out[positions[i].tobytes()] = (window[near].astype(np.int32), maps[row, near])
        return out

    def _reach(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(N, obstacles) True where an obstacle's bounding box reaches into the square
        [lo_k, hi_k] (rows of ``lo``, ``hi``)."""
        extent = self.__dict__.get("_extent")
        if extent is None:
            boxes = [(o.cx, o.cy, o.half_w, o.half_h) if isinstance(o, Box)
                     else (o.cx, o.cy, o.radius, o.radius) for o in self.world.obstacles]
            b = np.array(boxes, dtype=float).reshape(-1, 4)
            extent = self._extent = (b[:, :2] - b[:, 2:], b[:, :2] + b[:, 2:])
            self._window_models = {}
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        return np.all((extent[1][None] >= lo[:, None]) & (extent[0][None] <= hi[:, None]), axis=2)

    def _obstacle_model(self, reach: np.ndarray) -> "LightModel":
        """The exact model of this world with only the obstacles ``reach`` (indices): those
        reaching into a light's square grown by the cut-off. An obstacle wholly outside it is
        farther than the cut-off from the light, so only light that travelled more than the
        cut-off bounces off it, and no segment from the light to a point within the cut-off
        crosses it. Kept per obstacle subset."""
        if reach.size == len(self.world.obstacles):
            return self
        key = reach.tobytes()
        model = self._window_models.get(key)
        if model is None:
            world = replace(self.world, obstacles=tuple(self.world.obstacles[i] for i in reach))
            model = LightModel(world, self.n_reflections, self.intensity_constant,
                               self.clip_distance, self.n_rays)
            if len(self._window_models) > 256:
                self._window_models.clear()
            self._window_models[key] = model
        return model

    def _store(self, key, entry) -> None:
        self._cache[key] = entry
        self._cache_bytes += entry[0].nbytes + entry[1].nbytes
        while self._cache_bytes > CACHE_BYTES and len(self._cache) > 1:
            _, (idx, val) = self._cache.popitem(last=False)
            self._cache_bytes -= idx.nbytes + val.nbytes

    def exact_unit_maps(self, positions: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(N, M): the exact model (no cut-off) at each point from each light at brightness 1."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        maps = self._direct(positions, points)
        if self.n_reflections:
            maps += self._reflected(positions, points)
        return self.intensity_constant * maps

    def _falloff(self, d: np.ndarray) -> np.ndarray:
        return 1.0 / np.maximum(d, self.clip_distance) ** 2

    def _direct(self, positions: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Exact line-of-sight term 1/d^2 (unit light, P = 1)."""
        diff = points[None, :, :] - positions[:, None, :]
        d = np.linalg.norm(diff, axis=2)
        if not self.world.obstacles:
            return self._falloff(d)
        with np.errstate(invalid="ignore", divide="ignore"):
            dirs = np.where(d[..., None] > 0, diff / d[..., None], 1.0)
        fan = np.repeat(np.arange(positions.shape[0]), points.shape[0])
        t, _, _ = self.world.ray_cast_fans(positions, fan, dirs.reshape(-1, 2),
                                          distances_only=True)
        visible = (t.reshape(d.shape) > d) | (d == 0.0)
        return np.where(visible, self._falloff(d), 0.0)

    def _wall_exit(self, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the workspace boundary along each ray, and whether that wall is
        vertical (x = const; else horizontal). origins, dirs: (K, 2)."""
        x0, y0, x1, y1 = self.world.bounds
        dx, dy = dirs[:, 0], dirs[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(dx != 0, (np.where(dx > 0, x1, x0) - origins[:, 0]) / dx, np.inf)
            ty = np.where(dy != 0, (np.where(dy > 0, y1, y0) - origins[:, 1]) / dy, np.inf)
        vertical = tx <= ty
        return np.maximum(np.where(vertical, tx, ty), 0.0), vertical

    def _segment_lengths(self, origin: np.ndarray, direction: np.ndarray, t_hit: np.ndarray,
                         normal: np.ndarray, refl: np.ndarray, need_lengths: bool):
        """Where each ray ends - the first obstacle or the workspace wall - as (length, normal,
        reflectivity) of that surface. Without ``need_lengths`` the lengths are right only for
        the rays that go on (reflectivity > 0), which is all a non-final bounce uses.

        With open walls and every obstacle clear of them, a ray that hits an obstacle reaches
        it before any wall, and a ray that hits none leaves the workspace and is lost: the wall
        distances are then needed only for the rays that hit nothing, and only for a deposit.
        """
        hit = np.isfinite(t_hit)
        if not self.world.reflective_walls and self.world.obstacles_clear_of_walls:
            if not need_lengths:
                return t_hit, normal, refl
            length = t_hit.copy()
            lost = np.flatnonzero(~hit)
            length[lost] = self._wall_exit(origin[lost], direction[lost])[0]
            return length, normal, refl
        t_wall, vertical = self._wall_exit(origin, direction)
        on_wall = t_wall < t_hit
        if self.world.reflective_walls:
            wall_normal = np.zeros_like(direction)
            axis = (~vertical).astype(int)
            rows = np.arange(axis.size)
            wall_normal[rows, axis] = -np.sign(direction[rows, axis])
            normal = np.where(on_wall[:, None], wall_normal, normal)
            refl = np.where(on_wall, self.world.wall_reflectivity, refl)
        else:
            refl = np.where(on_wall, 0.0, refl)
        return np.minimum(t_hit, t_wall), normal, refl

    def _reflected(self, positions: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Sum over bounces 1..k of the wedge estimator (unit light, P = 1)."""
        n, m = positions.shape[0], points.shape[0]
        out = np.zeros(n * m)
        if m == 0:
            return out.reshape(n, m)
        emitting = np.flatnonzero(self.world.in_workspace(positions)
                                  & ~self.world.in_obstacle(positions))
        light = np.repeat(emitting, self.n_rays)
        origin = np.repeat(positions[emitting], self.n_rays, axis=0)
        direction = np.tile(self._ray_dirs, (emitting.size, 1))
        travelled = np.zeros(light.size)
        gain = np.ones(light.size)
        tiles = _PointTiles.of(points)
        for bounce in range(self.n_reflections + 1):
            if bounce == 0:  # every ray leaves its light: cull boxes by angle
                t_hit, normal, refl = self.world.ray_cast_fans(positions, light, direction)
            else:
                t_hit, normal, refl = self.world.ray_cast(origin, direction)
            last = bounce == self.n_reflections
            length, normal, refl = self._segment_lengths(origin, direction, t_hit, normal, refl,
                                                         need_lengths=bounce > 0)
            if bounce:
                self._deposit(out, m, points, tiles, light, origin, direction, travelled,
                              length, gain)
            if last:
                break
            keep = np.flatnonzero(refl > 0.0)
            light, normal, length = light[keep], normal[keep], length[keep]
            d = direction[keep]
            origin = origin[keep] + length[:, None] * d + _PUSH * normal
            direction = d - 2.0 * np.einsum("ki,ki->k", d, normal)[:, None] * normal
            travelled = travelled[keep] + length
            gain = gain[keep] * refl[keep]
        return out.reshape(n, m)

    def _deposit(self, out, m, points, tiles, light, origin, direction, travelled, length,
                 gain) -> None:
        """Add each reflected segment's light to the points inside its wedge (see module doc).

        A point's wedge is found from its angle at each virtual source; only the (source,
        point) pairs that ``_wedge_candidates`` cannot rule out (a superset of the lit ones)
        are looked up, in the order of the full (source, point) product, so every sum is
        formed in the same order as over the full product: the same values, bit for bit.
        """
        if light.size == 0:
            return
        n_rays = self.n_rays
        width = 2 * np.pi / n_rays
        source = origin - travelled[:, None] * direction
        ray_bin = np.floor(np.arctan2(direction[:, 1], direction[:, 0]) / width).astype(int) % n_rays
        group, heads = _group_by_source(light, source)
        # One table row per (light, virtual source), flattened: the segment of each wedge, or
        # -1. A point's angle a in [-pi, pi] gives b = floor(a / width) in [-n/2 - 1, n/2]
        # (rounding near +-pi can reach either end); the row holds wedge b mod n at b + n/2 + 1,
        # so lookups need no modulo.
        half, stride = n_rays // 2, n_rays + 2
        table = np.full(heads.size * stride, -1)
        row_start = group * stride
        low, high = ray_bin <= half, ray_bin >= half - 1
        table[row_start[low] + ray_bin[low] + half + 1] = np.flatnonzero(low)
        table[row_start[high] + ray_bin[high] - half + 1] = np.flatnonzero(high)
        head_source = source[heads]
        index, weight = [], []
        for g_idx, p_idx in _wedge_candidates(tiles, head_source, group, ray_bin, travelled,
                                              length, n_rays):
            rel_x = points[p_idx, 0] - head_source[g_idx, 0]
            rel_y = points[p_idx, 1] - head_source[g_idx, 1]
            point_bin = np.arctan2(rel_y, rel_x)
            point_bin /= width
            np.floor(point_bin, out=point_bin)
            point_bin += g_idx * stride + half + 1
            seg = table[point_bin.astype(int)]
            lit = np.flatnonzero(seg >= 0)
            s, p_idx = seg[lit], p_idx[lit]
            along = ((points[p_idx, 0] - origin[s, 0]) * direction[s, 0]
                     + (points[p_idx, 1] - origin[s, 1]) * direction[s, 1])
            ok = np.flatnonzero((along >= 0.0) & (along <= length[s]))
            s, p_idx, lit = s[ok], p_idx[ok], lit[ok]
            dx, dy = rel_x[lit], rel_y[lit]
            d = np.sqrt(dx * dx + dy * dy)  # np.linalg.norm(axis=1) of (dx, dy), same arithmetic
            index.append(light[s] * m + p_idx)
            weight.append(gain[s] * self._falloff(d))
        if index:
                out += np.bincount(np.concatenate(index), weights=np.concatenate(weight),
                               minlength=out.size)


@dataclass(frozen=True)
class _PointTiles:
    """Query points grouped into square tiles, for culling (virtual source, point) pairs a
    tile at a time: ``members`` lists the points tile by tile (ascending within a tile),
    tile t holding ``members[start[t]:start[t] + count[t]]``, all within ``radius[t]`` of
    ``centre[t]``."""

    members: np.ndarray
    start: np.ndarray
    count: np.ndarray
    centre: np.ndarray
    radius: np.ndarray

    #: points per tile on a uniform grid of points (the tile side follows from it)
    PER_TILE = 16

    @classmethod
    def of(cls, points: np.ndarray) -> "_PointTiles":
        lo = points.min(axis=0)
        extent = float(np.max(points.max(axis=0) - lo))
        side = max(extent * np.sqrt(cls.PER_TILE / points.shape[0]), 1e-6)
        cell = np.floor((points - lo) / side).astype(np.int64)
        key = cell[:, 1] * (int(cell[:, 0].max()) + 1) + cell[:, 0]
        members = np.argsort(key, kind="stable")
        _, start, count = np.unique(key[members], return_index=True, return_counts=True)
        tile = np.repeat(np.arange(start.size), count)
        p = points[members]
        centre = 0.5 * (np.minimum.reduceat(p, start) + np.maximum.reduceat(p, start))
        radius = np.maximum.reduceat(np.linalg.norm(p - centre[tile], axis=1), start)
        return cls(members, start, count, centre, radius)


#: candidate (source, tile) pairs tested at once (bounds the temporaries of the culling)
_CULL_CHUNK = 1 << 21


def _wedge_candidates(tiles: _PointTiles, head_source: np.ndarray, group: np.ndarray,
                      ray_bin: np.ndarray, travelled: np.ndarray, length: np.ndarray,
                      n_rays: int):
    """Yield (source, point) index arrays, in ascending (source, point-in-tile) blocks, that
    contain every pair whose point may lie in one of the source's wedges.

    A point lit by segment s of virtual source V lies at a distance from V between s's start
    (``travelled``) and its end (``travelled + length``, over cos of a wedge width: the point
    and the ray share an angular bin), and at an angle inside the bins of V's segments. Per
    source, the bins give the shortest arc that covers them (if it is under pi: two
    half-planes; else no angular bound), the segments the radial range; a tile is kept when
    the disc around its points meets both. Slacks (1e-6 m, 1e-6 rad) cover the rounding of
    the lookup and the 1e-7 m merging of virtual sources. For a fixed point the pairs come
    in ascending source order, as in the full product.
    """
    n_groups = head_source.shape[0]
    width = 2 * np.pi / n_rays
    r_min = np.full(n_groups, np.inf)
    np.minimum.at(r_min, group, travelled)
    r_max = np.zeros(n_groups)
    np.maximum.at(r_max, group, travelled + length)
    r_min -= 1e-6
    r_max = (r_max + 1e-6) / np.cos(width + 1e-6)
    # shortest covering arc of each source's bins: the complement of its largest gap
    order = np.lexsort((ray_bin, group))
    g_sorted, b_sorted = group[order], ray_bin[order]
    first = np.searchsorted(g_sorted, np.arange(n_groups))
    nxt = np.arange(order.size) + 1
    last = np.append(g_sorted[1:] != g_sorted[:-1], True)
    nxt[last] = first[g_sorted[last]]
    gap = b_sorted[nxt] - b_sorted                           # to the next bin ...
    gap[last] += n_rays                                      # ... or around to the first
    best = np.lexsort((gap, g_sorted))
    end_elem = best[np.append(g_sorted[best][1:] != g_sorted[best][:-1], True)]
    arc_start = b_sorted[nxt[end_elem]] * width - 1e-6
    arc_span = (n_rays - gap[end_elem] + 1) * width + 2e-6
    bounded = arc_span < np.pi - 1e-3
    e0 = np.stack([np.cos(arc_start), np.sin(arc_start)], axis=1)
    e1 = np.stack([np.cos(arc_start + arc_span), np.sin(arc_start + arc_span)], axis=1)
    per_chunk = max(1, _CULL_CHUNK // tiles.centre.shape[0])
    for g0 in range(0, n_groups, per_chunk):
        g = slice(g0, g0 + per_chunk)
        rx = tiles.centre[:, 0] - head_source[g, 0:1]
        ry = tiles.centre[:, 1] - head_source[g, 1:2]
        dist = np.sqrt(rx * rx + ry * ry)
        slack = tiles.radius + 1e-9
        keep = (dist >= r_min[g, None] - slack) & (dist <= r_max[g, None] + slack)
        keep &= ~bounded[g, None] | ((e0[g, 0:1] * ry - e0[g, 1:2] * rx >= -slack)
                                     & (rx * e1[g, 1:2] - ry * e1[g, 0:1] >= -slack))
        g_of, t_of = np.nonzero(keep)
        if g_of.size == 0:
            continue
        counts = tiles.count[t_of]
        offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
        yield (np.repeat(g_of + g0, counts),
               tiles.members[np.repeat(tiles.start[t_of], counts) + offsets])


def _group_by_source(light: np.ndarray, source: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group segments by (light, virtual source) with sources closer than _V_RESOLUTION
    merged: the group of each segment (groups numbered in (light, x, y) order) and the first
    segment of each group."""
    q = np.round(source / _V_RESOLUTION).astype(np.int64)
    qx, qy = q[:, 0], q[:, 1]
    order = np.lexsort((qy, qx, light))
    lo, qx, qy = light[order], qx[order], qy[order]
    new_group = np.ones(order.size, dtype=bool)
    new_group[1:] = (lo[1:] != lo[:-1]) | (qx[1:] != qx[:-1]) | (qy[1:] != qy[:-1])
    group = np.empty(order.size, dtype=int)
    group[order] = np.cumsum(new_group) - 1
    return group, order[new_group]

"""The placer's unit maps on a large map: the cut-off light model, on demand, cached.

On a level with ``light_cutoff`` (core/light/lighting.py, "Cut-off") the transport basis (a map
of a unit light at every lattice node, nodes x cells: 3.1 GB at 100x100) is replaced by this
provider: a light's map is computed by the level's 1-reflection model when a position is first
asked for, only at the cells within the cut-off, and kept in the model's cache; the maps of the
placer's candidate lattice, computed at its first placement, are reused by every later one.
Memory: the cached maps, at most ``lighting.CACHE_BYTES``, and the Nelder-Mead placer's lattice
maps (``CutoffLattice``, at most ``LATTICE_BYTES``); the estimate the footprint uses is
``cutoff_bytes``.
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from scipy import sparse

from lightplace_ros.core.light.lighting import CACHE_BYTES, LightConfiguration, LightModel
from lightplace_ros.core.light.transport import lattice_axis, lattice_spacing_for

#: bytes of one stored map entry: a float64 value and an int32 cell index
ENTRY_BYTES = 12
#: bytes of node maps a ``CutoffLattice`` keeps (least recently used dropped first; a 100-step
#: mission at 100x100 touched ~6,000 nodes, ~100 MiB)
LATTICE_BYTES = 128 * 2**20


class CutoffMaps:
    """Unit maps of a cut-off ``model`` at fixed ``points`` (the free cells), for the placer
    (``UnitMapProvider``) and the mission's set-up (it stands where the transport basis does)."""

    def __init__(self, model: LightModel, points: np.ndarray) -> None:
        if model.cutoff is None:
            raise ValueError("CutoffMaps needs a light model with a cut-off")
        self.model = model
        self.points = np.array(points, dtype=float).reshape(-1, 2)
        self.points.flags.writeable = False
        self.cutoff = model.cutoff

    def sparse_unit_maps(self, positions: np.ndarray) -> sparse.csr_matrix:
        return self.model.sparse_unit_maps(positions, self.points)

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        """(N, M) maps of unit lights at ``positions`` (zero beyond the cut-off)."""
        return self.sparse_unit_maps(positions).toarray()

    def combined(self, positions: np.ndarray, brightness: np.ndarray) -> np.ndarray:
        """(M,) ``brightness @ unit_maps(positions)`` without the dense (N, M) maps."""
        return self.sparse_unit_maps(positions).T @ np.asarray(brightness, dtype=float)

    def intensity(self, config: LightConfiguration) -> np.ndarray:
        return self.combined(config.positions, config.brightness)

    def lattice(self) -> "CutoffLattice":
        """The Nelder-Mead placer's blended lattice maps (``CutoffLattice``), one per provider,
        so the node maps of one placement serve the next."""
        lattice = self.__dict__.get("_lattice")
        if lattice is None:
            world = self.model.world
            lattice = self._lattice = CutoffLattice(
                self, lattice_spacing_for(world.nx, world.ny, world.spacing))
        return lattice


class CutoffLattice:
    """Nelder-Mead's light model on a cut-off level: the cut-off maps of a lattice of light
    positions (half a cell apart, ``transport.lattice_spacing_for`` a large grid), computed
    when a light first comes near a node and kept, and a light anywhere the bilinear blend of
    its four surrounding nodes, by the transport basis's rule (``core/light/transport.py``:
    nodes in obstacles get zero weight and the rest are renormalised; a light whose four
    nodes are all in obstacles takes its own cut-off map). This is what the Nelder-Mead
    placer sees on every level: a transport basis on the others (the 0.05 m or half-cell
    lattice), this one here, built on demand, since Nelder-Mead moves every light a little at
    every step and the exact cut-off map of each moved light (~2.5 ms) would cost every
    evaluation ~0.12 s at 100x100 (49 lights), while nearby nodes are mostly already known.
    The nodes an evaluation misses are computed together (``LightModel._compute_windows``; a
    cut-off map does not depend on the lights computed with it), so the value of a position
    does not depend on what was asked before.
    Memory: the node maps, at most ``max_bytes`` (least recently used dropped first)."""

    def __init__(self, maps: CutoffMaps, spacing: float, max_bytes: int = LATTICE_BYTES) -> None:
        self.maps = maps
        self.model = maps.model
        self.points = maps.points
        self.cutoff = maps.cutoff
        world = self.model.world
        x0, y0, x1, y1 = world.bounds
        self.xs, self.ys = lattice_axis(x0, x1, spacing), lattice_axis(y0, y1, spacing)
        gx, gy = np.meshgrid(self.xs, self.ys)
        self.nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)   # node k = iy * len(xs) + ix
        self.valid = world.sdf(self.nodes) > 0.0
        self.max_bytes = int(max_bytes)
        self._node_maps: OrderedDict = OrderedDict()
        self._bytes = 0
        self.computed = 0    # node maps computed so far (a node dropped and asked again counts twice)
        nx, ny = self.xs.size, self.ys.size
        self._origin = np.array([self.xs[0], self.ys[0]])
        self._scale = np.array([(nx - 1) / (self.xs[-1] - self.xs[0]),
                                (ny - 1) / (self.ys[-1] - self.ys[0])])
        self._top, self._last = np.array([nx - 1.0, ny - 1.0]), np.array([nx - 2, ny - 2])
        self._offsets = np.array([0, 1, nx, nx + 1])
        self._validf = self.valid.astype(float)

    def _blend(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 4) node indices, weights (zero on invalid nodes, renormalised) and the orphans
        (all four invalid): ``TransportBasis._blend``'s arithmetic."""
        f = np.minimum(np.maximum((positions - self._origin) * self._scale, 0.0), self._top)
        i = np.minimum(f.astype(int), self._last)
        t = f - i
        nodes = (i[:, 0] + i[:, 1] * self.xs.size)[:, None] + self._offsets
        ut = np.concatenate([1.0 - t, t], axis=1)
        weights = ut[:, [0, 2, 0, 2]] * ut[:, [1, 1, 3, 3]]
        weights *= self._validf[nodes]
        total = weights.sum(axis=1, keepdims=True)
        orphan = total[:, 0] == 0.0
        weights = np.divide(weights, total, out=np.zeros_like(weights), where=~orphan[:, None])
        return nodes, weights, orphan

    def _node_entries(self, ks: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """The maps of nodes ``ks``, the missing ones computed in one call (a light's corners
        share a window; a cut-off map does not depend on the lights computed with it)."""
        missing = [int(k) for k in dict.fromkeys(ks.tolist()) if k not in self._node_maps]
        if missing:
            fresh = self.model._compute_windows(self.nodes[missing], self.points)
            for k in missing:
                entry = fresh[self.nodes[k].tobytes()]
                self.computed += 1
                self._node_maps[k] = entry
                self._bytes += entry[0].nbytes + entry[1].nbytes
        entries = []
        for k in ks.tolist():
            self._node_maps.move_to_end(k)
            entries.append(self._node_maps[k])
        while self._bytes > self.max_bytes and len(self._node_maps) > len(entries):
            _, (idx, val) = self._node_maps.popitem(last=False)
            self._bytes -= idx.nbytes + val.nbytes
        return entries

    def combined(self, positions: np.ndarray, brightness: np.ndarray) -> np.ndarray:
        """(M,) ``brightness @ unit_maps(positions)``: each light's nonzero corner maps,
        weighted, summed at their cells in light and corner order (then the orphans' own)."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        brightness = np.asarray(brightness, dtype=float)
        nodes, weights, orphan = self._blend(positions)
        used = weights > 0.0
        entries = self._node_entries(nodes[used])
        if entries:
            lengths = np.array([e[0].size for e in entries])
            values = (np.concatenate([e[1] for e in entries])
                      * np.repeat((weights * brightness[:, None])[used], lengths))
            out = np.bincount(np.concatenate([e[0] for e in entries]), weights=values,
                              minlength=self.points.shape[0])
        else:
            out = np.zeros(self.points.shape[0])
        if orphan.any():
            out += self.maps.combined(positions[orphan], brightness[orphan])
        return out

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        """(N, M) blended maps of unit lights at ``positions``."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        return np.stack([self.combined(p[None], np.ones(1)) for p in positions])

    def intensity(self, config: LightConfiguration) -> np.ndarray:
        return self.combined(config.positions, config.brightness)

    @property
    def nbytes(self) -> int:
        return self._bytes


def cells_within(cutoff: float, spacing: float) -> int:
    """Cells of ``spacing`` m whose centres lie within ``cutoff`` m of a light (upper bound)."""
    return int(math.ceil(math.pi * (cutoff + spacing) ** 2 / spacing ** 2))


def cutoff_bytes(grid: tuple[int, int], spacing: float, cutoff: float,
                 candidate_spacing: float) -> int:
    """Estimated peak bytes of the cut-off light model of a mission: the caches (the placer's
    candidate maps, the configured lights', the truth's), at most ``CACHE_BYTES`` per model
    (prediction and truth), and the placer's sparse candidate maps, by candidate and by cell
    (2 copies), with the lazy Gram's columns (candidates x candidates at most, float64)."""
    nx, ny = (int(v) for v in grid)
    n = nx * ny
    per_map = min(cells_within(cutoff, spacing), n) * ENTRY_BYTES
    candidates = math.ceil(nx * spacing / candidate_spacing) * math.ceil(ny * spacing / candidate_spacing)
    cache = min(candidates * per_map, CACHE_BYTES)
    improved = 2 * candidates * per_map + candidates * candidates * 8
    return 2 * cache + max(improved, nelder_mead_bytes(grid, spacing, cutoff))


#: bytes per 2 cm cell of the Nelder-Mead margin table while it is built (the points, their
#: clearance and depth, the stand-ins and the intruders' queries; 24 bytes a cell are kept)
TABLE_CELL_BYTES = 64
#: bytes per point of the 2.5 cm lattice invalid positions are projected onto
PROJECTION_POINT_BYTES = 16


def nelder_mead_bytes(grid: tuple[int, int], spacing: float, cutoff: float) -> int:
    """Estimated peak bytes of the Nelder-Mead placer on a cut-off level: the lattice's node
    maps (``CutoffLattice``: every node near which a light came, at most ``LATTICE_BYTES``),
    the margin table of 2 cm cells over the workspace (``placement_search._MarginTable``) and
    the 2.5 cm projection lattice (``PlacementProblem.fine_lattice``)."""
    nx, ny = (int(v) for v in grid)
    per_map = min(cells_within(cutoff, spacing), nx * ny) * ENTRY_BYTES
    step = lattice_spacing_for(nx, ny, spacing)
    nodes = math.ceil(nx * spacing / step + 1) * math.ceil(ny * spacing / step + 1)
    table = math.ceil(nx * spacing / 0.02 + 1) * math.ceil(ny * spacing / 0.02 + 1)
    fine = math.ceil(nx * spacing / 0.025) * math.ceil(ny * spacing / 0.025)
    return (min(nodes * per_map, LATTICE_BYTES) + table * TABLE_CELL_BYTES
            + fine * PROJECTION_POINT_BYTES)

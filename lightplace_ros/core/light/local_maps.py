"""The placer's unit maps on a large map: the cut-off light model, on demand, cached.

On a level with ``light_cutoff`` (core/light/lighting.py, "Cut-off") the transport basis (a map
of a unit light at every lattice node, nodes x cells: 3.1 GB at 100x100) is replaced by this
provider: a light's map is computed by the level's 1-reflection model when a position is first
asked for, only at the cells within the cut-off, and kept in the model's cache; the maps of the
placer's candidate lattice, computed at its first placement, are reused by every later one.
Memory: the cached maps, at most ``lighting.CACHE_BYTES``; the estimate the footprint uses is
``cutoff_bytes``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import sparse

from lightplace_ros.core.light.lighting import CACHE_BYTES, LightConfiguration, LightModel

#: bytes of one stored map entry: a float64 value and an int32 cell index
ENTRY_BYTES = 12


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
    return 2 * cache + 2 * candidates * per_map + candidates * candidates * 8

"""Precomputed light-transport basis of one world: unit-light maps on a fine lattice.

L^s(x) = sum_i b_i M(p_i, x) is linear in brightness, and obstacles do not move, so the map
M(p, .) of a unit light at every node p of a lattice over the workspace is computed once per
world with the exact model; a light anywhere is then a bilinear blend of its four surrounding
nodes. Nodes inside obstacles hold no valid map: they get zero weight and the remaining
weights are renormalised, so a light next to a wall is not darkened by the wall's interior.
A position whose four nodes are all invalid (a narrow gap) falls back to the exact model.
"""
from __future__ import annotations

import numpy as np

from lightplace_ros.core.lighting import LightConfiguration, LightModel


class TransportBasis:
    """Unit-light maps of ``model`` at the lattice nodes, for fixed query ``points`` (M, 2)."""

    def __init__(self, model: LightModel, points: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                 maps: np.ndarray, valid: np.ndarray) -> None:
        self.model = model
        self.points = points
        self.xs, self.ys = xs, ys
        self.maps = maps        # (len(ys) * len(xs), M), node k = iy * len(xs) + ix
        self.valid = valid      # (len(ys) * len(xs),) node outside every obstacle

    @classmethod
    def build(cls, model: LightModel, points: np.ndarray, lattice_spacing: float = 0.05,
              chunk: int = 64) -> "TransportBasis":
        """Evaluate ``model`` for a unit light at each lattice node (spacing <= lattice_spacing)."""
        if not lattice_spacing > 0:
            raise ValueError(f"lattice_spacing must be positive, got {lattice_spacing}")
        points = np.array(points, dtype=float).reshape(-1, 2)
        x0, y0, x1, y1 = model.world.bounds
        xs = np.linspace(x0, x1, int(np.ceil((x1 - x0) / lattice_spacing)) + 1)
        ys = np.linspace(y0, y1, int(np.ceil((y1 - y0) / lattice_spacing)) + 1)
        gx, gy = np.meshgrid(xs, ys)
        nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
        valid = model.world.sdf(nodes) > 0.0
        maps = np.zeros((nodes.shape[0], points.shape[0]))
        index = np.flatnonzero(valid)
        for start in range(0, index.size, chunk):
            rows = index[start:start + chunk]
            maps[rows] = model.unit_maps(nodes[rows], points)
        return cls(model, points, xs, ys, maps, valid)

    def _corners(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 4) node indices and bilinear weights (zero on invalid nodes, renormalised)."""
        nx = self.xs.size
        fx = np.interp(positions[:, 0], self.xs, np.arange(nx))
        fy = np.interp(positions[:, 1], self.ys, np.arange(self.ys.size))
        ix = np.minimum(fx.astype(int), nx - 2)
        iy = np.minimum(fy.astype(int), self.ys.size - 2)
        tx, ty = fx - ix, fy - iy
        base = iy * nx + ix
        nodes = np.stack([base, base + 1, base + nx, base + nx + 1], axis=1)
        weights = np.stack([(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty], axis=1)
        weights = weights * self.valid[nodes]
        total = weights.sum(axis=1, keepdims=True)
        return nodes, np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        """(N, M) interpolated maps of unit lights at ``positions`` (N, 2)."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        nodes, weights = self._corners(positions)
        out = np.einsum("nk,nkm->nm", weights, self.maps[nodes])
        orphans = np.flatnonzero(weights.sum(axis=1) == 0)
        if orphans.size:
            out[orphans] = self.model.unit_maps(positions[orphans], self.points)
        return out

    def intensity(self, config: LightConfiguration) -> np.ndarray:
        """(M,) light of a configuration at the basis points."""
        nodes, weights = self._corners(config.positions)
        out = (weights * config.brightness[:, None]).ravel() @ self.maps[nodes.ravel()]
        orphans = np.flatnonzero(weights.sum(axis=1) == 0)
        if orphans.size:
            out += config.brightness[orphans] @ self.model.unit_maps(config.positions[orphans], self.points)
        return out

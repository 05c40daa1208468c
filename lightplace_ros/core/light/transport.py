"""Precomputed light-transport basis of one world: unit-light maps on a fine lattice.

L^s(x) = sum_i b_i M(p_i, x) is linear in brightness, and obstacles do not move, so the map
M(p, .) of a unit light at every node p of a lattice over the workspace is computed once per
world with the exact model; a light anywhere is then a bilinear blend of its four surrounding
nodes. Nodes inside obstacles hold no valid map: they get zero weight and the remaining
weights are renormalised, so a light next to a wall is not darkened by the wall's interior.
A position whose four nodes are all invalid (a narrow gap) falls back to the exact model.

Lattice spacing (``lattice_spacing_for``): 0.05 m (1/7 of the paper's 0.35 m cell) while the
basis at that spacing fits ``BASIS_BUDGET_BYTES`` (256 MiB; every grid up to 28x28 cells of
0.35 m, so the 13x13 levels keep their basis bit for bit); beyond it, half the cell spacing,
so cell centres, corners and edge midpoints are nodes. Why coarser rather than on demand: the
improved placer reads the four nodes around each of its cell-centre candidates, which at
0.05 m are four distinct nodes per cell (0.175 m = 3.5 steps from the nearest node), plus the
nodes its off-lattice refinement walks over; a node costs ~2 ms of the exact model at 76
obstacles (40x40: 1433 points), so computing touched nodes on demand would still cost ~6k+
nodes, spread over the first placements and beyond their 5 s budget, where the 0.175 m
lattice is 6.6k nodes in all, built once (~10 s, 75 MB at 40x40; the 0.05 m basis would be
79k nodes, ~900 MB and ~3 min). The price is a coarser interpolation (error figures:
``lightplace bench``, group lighting).
"""
from __future__ import annotations

import numpy as np

from lightplace_ros.core.light.lighting import LightConfiguration, LightModel


#: default lattice node spacing (m) of the basis: 0.05 m = 1/7 of the 0.35 m cell
LATTICE_SPACING = 0.05
#: largest basis (bytes) built at ``LATTICE_SPACING``; a larger grid gets a coarser lattice
BASIS_BUDGET_BYTES = 256 * 2**20
FLOAT_BYTES = 8


def lattice_axis(low: float, high: float, lattice_spacing: float) -> np.ndarray:
    """Node coordinates of one lattice axis: ``[low, high]`` in equal steps <= the spacing."""
    return np.linspace(low, high, int(np.ceil((high - low) / lattice_spacing)) + 1)


def lattice_spacing_for(nx: int, ny: int, spacing: float) -> float:
    """The basis lattice spacing of an ``nx`` x ``ny`` grid of ``spacing`` m cells:
    ``LATTICE_SPACING`` if a basis of every cell at it fits ``BASIS_BUDGET_BYTES``, else half
    the cell spacing (see the module docstring)."""
    nodes = (lattice_axis(0.0, nx * spacing, LATTICE_SPACING).size
             * lattice_axis(0.0, ny * spacing, LATTICE_SPACING).size)
    fits = nodes * nx * ny * FLOAT_BYTES <= BASIS_BUDGET_BYTES
    return LATTICE_SPACING if fits else max(LATTICE_SPACING, spacing / 2)

_WX = np.array([0, 2, 0, 2])   # columns of [ux, uy, tx, ty] giving the x weight of each corner
_WY = np.array([1, 1, 3, 3])   # ... and the y weight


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
    def build(cls, model: LightModel, points: np.ndarray, lattice_spacing: float | None = None,
              chunk: int = 64) -> "TransportBasis":
        """Evaluate ``model`` for a unit light at each lattice node (spacing <= lattice_spacing;
        None: ``lattice_spacing_for`` the model's world)."""
        world = model.world
        if lattice_spacing is None:
            lattice_spacing = lattice_spacing_for(world.nx, world.ny, world.spacing)
        if not lattice_spacing > 0:
            raise ValueError(f"lattice_spacing must be positive, got {lattice_spacing}")
        points = np.array(points, dtype=float).reshape(-1, 2)
        x0, y0, x1, y1 = world.bounds
        xs, ys = lattice_axis(x0, x1, lattice_spacing), lattice_axis(y0, y1, lattice_spacing)
        gx, gy = np.meshgrid(xs, ys)
        nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
        valid = world.sdf(nodes) > 0.0
        maps = np.zeros((nodes.shape[0], points.shape[0]))
        index = np.flatnonzero(valid)
        for start in range(0, index.size, chunk):
            rows = index[start:start + chunk]
            maps[rows] = model.unit_maps(nodes[rows], points)
        return cls(model, points, xs, ys, maps, valid)

    def _corners(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 4) node indices and bilinear weights (zero on invalid nodes, renormalised)."""
        nodes, weights, _ = self._blend(positions)
        return nodes, weights

    def _blend(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node indices, bilinear weights and the orphan mask (all four nodes invalid).

        The lattice is uniform, so the fractional node coordinate is plain arithmetic
        ((p - x0) / step, clamped to the lattice like ``np.interp``), not a search; both axes
        are done at once to keep the per-call numpy overhead small (this runs once per
        placement objective evaluation).
        """
        lat = self.__dict__.get("_lattice")
        if lat is None:
            nx, ny = self.xs.size, self.ys.size
            lat = self._lattice = (
                np.array([self.xs[0], self.ys[0]]),
                np.array([(nx - 1) / (self.xs[-1] - self.xs[0]), (ny - 1) / (self.ys[-1] - self.ys[0])]),
                np.array([nx - 1.0, ny - 1.0]), np.array([nx - 2, ny - 2]), np.array([1, nx]),
                np.array([0, 1, nx, nx + 1]), self.valid.astype(float))
        origin, scale, top, last, stride, offsets, valid = lat
        f = np.minimum(np.maximum((positions - origin) * scale, 0.0), top)
        i = np.minimum(f.astype(int), last)
        t = f - i
        nodes = (i[:, 0] + i[:, 1] * stride[1])[:, None] + offsets
        ut = np.concatenate([1.0 - t, t], axis=1)              # [ux, uy, tx, ty]
        # [ux uy, tx uy, ux ty, tx ty]: the order of ``offsets``
        weights = ut[:, _WX] * ut[:, _WY]
        weights *= valid[nodes]
        total = weights.sum(axis=1, keepdims=True)
        orphan = total[:, 0] == 0.0
        if orphan.any():
            return nodes, np.divide(weights, total, out=np.zeros_like(weights), where=~orphan[:, None]), orphan
        return nodes, weights / total, orphan

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        """(N, M) interpolated maps of unit lights at ``positions`` (N, 2)."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        nodes, weights, orphan = self._blend(positions)
        out = np.matmul(weights[:, None, :], self.maps[nodes])[:, 0]
        if orphan.any():
            orphans = np.flatnonzero(orphan)
            out[orphans] = self.model.unit_maps(positions[orphans], self.points)
        return out

    def intensity(self, config: LightConfiguration) -> np.ndarray:
        """(M,) light of a configuration at the basis points."""
        return self.combined(config.positions, config.brightness)

    def combined(self, positions: np.ndarray, brightness: np.ndarray) -> np.ndarray:
        """(M,) ``brightness @ unit_maps(positions)`` in one product over the gathered nodes."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        brightness = np.asarray(brightness, dtype=float)
        nodes, weights, orphan = self._blend(positions)
        out = (weights * brightness[:, None]).ravel() @ self.maps[nodes.ravel()]
        if orphan.any():
            orphans = np.flatnonzero(orphan)
            out += brightness[orphans] @ self.model.unit_maps(positions[orphans], self.points)
        return out

    def objective_kernel(self, target: np.ndarray, n: int, norm: str = "l1"):
        """``f(positions, brightness) -> J(target - combined(positions, brightness))`` for
        ``n`` lights, J = sum |r| ("l1") or sum r^2 ("l2"), with preallocated buffers (the
        Nelder-Mead objective runs ~20k times).

        The same arithmetic as ``combined`` followed by ``residual_cost``, in the same order
        and with the same numpy kernels (so the value is bit-identical), only with far fewer
        temporaries and numpy calls. A configuration with an orphan light (all four nodes
        invalid) takes the ``combined`` path.
        """
        square = norm == "l2"
        self._blend(np.zeros((1, 2)))   # builds the cached lattice constants
        origin, scale, top, last, stride, offsets, valid = self._lattice
        maps, target = self.maps, np.array(target, dtype=float)
        f = np.empty((n, 2))
        i = np.empty((n, 2), dtype=int)
        xy = np.empty((n, 2, 2))        # [coordinate, (1 - t, t)]
        weights = np.empty((n, 4))      # [ux uy, tx uy, ux ty, tx ty], the order of ``offsets``
        w3 = weights.reshape(n, 2, 2)   # [y factor, x factor]
        flat = np.empty(n, dtype=int)
        nodes = np.empty((n, 4), dtype=int)
        nodes_flat = nodes.reshape(-1)
        on = np.empty((n, 4))
        total = np.empty((n, 1))
        wb = np.empty((n, 4))
        wb_flat = wb.reshape(-1)
        gathered = np.empty((4 * n, maps.shape[1]))
        light = np.empty(maps.shape[1])
        residual = np.empty(maps.shape[1])
        t = xy[:, :, 1]
        u = xy[:, :, 0]
        x_factor, y_factor = xy[:, None, 0, :], xy[:, 1, :, None]

        def objective(positions: np.ndarray, brightness: np.ndarray) -> float:
            np.subtract(positions, origin, out=f)
            np.multiply(f, scale, out=f)
            np.maximum(f, 0.0, out=f)
            np.minimum(f, top, out=f)
            np.copyto(i, f, casting="unsafe")          # f.astype(int)
            np.minimum(i, last, out=i)
            np.subtract(f, i, out=t)
            np.subtract(1.0, t, out=u)
            np.dot(i, stride, out=flat)
            np.add(flat[:, None], offsets, out=nodes)
            np.multiply(x_factor, y_factor, out=w3)
            valid.take(nodes, out=on, mode="clip")      # indices are in range
            np.multiply(weights, on, out=weights)
            weights.sum(axis=1, keepdims=True, out=total)
            if not total.all():                        # an orphan light: exact-model fallback
                residual_ = target - self.combined(positions, brightness)
                return float(np.sum(residual_ * residual_ if square else np.abs(residual_)))
            np.divide(weights, total, out=weights)
            np.multiply(weights, brightness[:, None], out=wb)
            maps.take(nodes_flat, axis=0, out=gathered, mode="clip")
            np.matmul(wb_flat, gathered, out=light)
            np.subtract(target, light, out=residual)
            if square:
                np.multiply(residual, residual, out=residual)
            else:
                np.abs(residual, out=residual)
            return float(residual.sum())

        return objective

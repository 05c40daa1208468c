"""Peak memory of a mission from its grid size, so that a grid too big is refused up front.

The big arrays of a mission grow with the number n of free cells (at most nx * ny, the bound
used here: a grid is refused before its obstacles are drawn). Float64 throughout:

* transport basis (``core/light/transport.py``): the map of a unit light at every node of a
  lattice over the workspace (spacing ``lattice_spacing_for`` the grid: 0.05 m, or half a cell
  where that would exceed ``BASIS_BUDGET_BYTES``), at every free cell: nodes x n; on a level
  with ``light_cutoff`` instead the cut-off maps (``core.light.local_maps.cutoff_bytes``: the
  placer's candidates x n, and each light's cells within the cut-off, cached);
* factor-graph belief (``core/belief/factor_graph.py``): 2n variables; up to ``dense_limit``
  the dense joint covariance (2n)^2, with the information matrix, its Cholesky factor, the
  inverse and the symmetrised result alive at once while it is formed (about 6 copies);
  beyond it ``core/belief/sparse_posterior.py``: block factors (b^2 per block of b, b the
  grid's shorter side), a few columns of 2n per measurement of a configuration and the
  covariance rows the planner asks for (``sparse_belief_bytes``), nothing n^2;
* residual-GP belief: kernel and posterior covariance over the cells (about 4 n^2) up to
  ``GP_FULL_COVARIANCE_CELLS`` cells; beyond, two m x n arrays for m measurements and the rows
  (the result, its product and the last call's prior rows, kept for the next);
* measurements: at most ``MEASUREMENTS`` in a mission (the terms above that grow with them);
* planner: the snapshot's covariance rows of the cells within the planning depth (at most
  ``REACH_ROWS`` of them) and the stacked rows of the joint they are summed from (3 rows x n).

Calibrated against the peak RSS of 3-step missions (25x25 to 50x50 grids) and, for the sparse
belief, of 90-measurement runs at 40x40 to 150x150 (``bench.belief.scaling_row``); the estimate
is meant to be on the safe side. Against whole missions on the warehouse levels (VmHWM, 30-100
steps, issue 34) it is 2.9-4.9x the peak: 434 MiB vs 151 MiB at 20x20 (baseline, 3 steps;
test_footprint checks this one), 848 vs 230 at 57x57 (baseline), 1755 vs 376-431 at 100x100
(baseline, proposed-improved), 3517 vs 630-712 at 150x150 (baseline 30 steps, proposed-improved
100 steps); most of the margin is the belief's term, sized for ``MEASUREMENTS`` (1000) readings
where these missions took 30-100, and ``BASE_BYTES`` (a 13x13 mission peaks at 173 MiB).
This is the one place to change when large grids get cheaper.
"""
from __future__ import annotations

import math
import os

from lightplace_ros.core.belief.params import GP_FULL_COVARIANCE_CELLS, load_belief_params
from lightplace_ros.core.belief.sparse_posterior import sparse_belief_bytes
from lightplace_ros.core.params import params_file
from lightplace_ros.core.light.local_maps import cutoff_bytes
from lightplace_ros.core.light.transport import FLOAT_BYTES, lattice_axis, lattice_spacing_for

#: the interpreter with numpy, scipy, gtsam and matplotlib loaded
BASE_BYTES = 300 * 2**20
#: copies of the (2n)^2 joint covariance alive while the dense factor-graph belief forms it
DENSE_COPIES = 6
#: n^2 copies of the residual GP's kernel and covariance (up to FULL_COVARIANCE_CELLS cells)
GP_COPIES = 4
#: the measurements a mission is sized for (1000 steps; the sparse beliefs keep columns per
#: measurement)
MEASUREMENTS = 1000
#: cells within the default planning depth of 15 moves (a diamond of 2 d (d + 1) + 1 cells),
#: each with 3 row copies of n values in the planner snapshot
REACH_ROWS, PLANNER_COPIES = 2 * 15 * 16 + 1, 3


def light_model_bytes(grid: tuple[int, int], spacing: float,
                      light_cutoff: float | None = None) -> int:
    """The light model's part of a mission's peak: the transport basis, or with a
    ``light_cutoff`` the cut-off maps (``local_maps.cutoff_bytes``)."""
    nx, ny = (int(v) for v in grid)
    if light_cutoff is not None:
        from lightplace_ros.core.decision.placement import PlacementParams
        return cutoff_bytes((nx, ny), spacing, light_cutoff, PlacementParams().large_candidate_spacing)
    step = lattice_spacing_for(nx, ny, spacing)
    lattice_nodes = lattice_axis(0.0, nx * spacing, step).size * lattice_axis(0.0, ny * spacing, step).size
    return lattice_nodes * nx * ny * FLOAT_BYTES


def mission_peak_bytes(grid: tuple[int, int], spacing: float, dense_limit: int,
                       light_cutoff: float | None = None) -> dict[str, int]:
    """Estimated peak bytes of a mission on a ``grid`` = (nx, ny) grid of ``spacing`` m whose
    factor graph stays dense up to ``dense_limit`` variables (``FactorGraphParams``), by part (``base``, ``transport basis``, ``belief``, ``planner``); the sum is the peak.
    ``light_cutoff``: the level's (``light_model_bytes``)."""
    nx, ny = (int(v) for v in grid)
    n = nx * ny
    rows = min(n, REACH_ROWS)
    factor_graph = (DENSE_COPIES * (2 * n) ** 2 * FLOAT_BYTES if 2 * n <= dense_limit
                    else sparse_belief_bytes(nx, ny, MEASUREMENTS, rows))
    gp = (GP_COPIES * n * n if n <= GP_FULL_COVARIANCE_CELLS
          else 2 * MEASUREMENTS * n + 3 * rows * n) * FLOAT_BYTES
    return {"base": BASE_BYTES,
            "transport basis": light_model_bytes((nx, ny), spacing, light_cutoff),
            "belief": max(factor_graph, gp),
            "planner": PLANNER_COPIES * min(n, REACH_ROWS) * n * FLOAT_BYTES}


def largest_dense_side(dense_limit: int) -> int:
    """The largest side s of a square grid whose factor graph (2 variables per cell, every
    cell free at most) stays within ``dense_limit`` variables."""
    return math.isqrt(dense_limit // 2)


def largest_square_grid(budget_bytes: float, spacing: float, dense_limit: int,
                        light_cutoff: float | None = None) -> int:
    """The largest side s such that a mission on an s x s grid fits in ``budget_bytes``
    (1 when not even a 2 x 2 grid fits)."""
    side = 1
    while sum(mission_peak_bytes((side + 1, side + 1), spacing, dense_limit,
                                 light_cutoff).values()) <= budget_bytes:
        side += 1
    return side


def grid_refusal(grid: tuple[int, int], spacing: float, dense_limit: int,
                 available_bytes: float, light_cutoff: float | None = None) -> str | None:
    """Why a mission on a ``grid`` of ``spacing`` m should not start, in one line, or None.

    One rule: the estimated peak memory must fit in ``available_bytes`` (beyond
    ``dense_limit`` variables the belief is the sparse one, exact at every size).
    """
    nx, ny = (int(v) for v in grid)
    parts = mission_peak_bytes(grid, spacing, dense_limit, light_cutoff)
    need = sum(parts.values())
    if need > available_bytes:
        side = largest_square_grid(available_bytes, spacing, dense_limit, light_cutoff)
        biggest = max(parts, key=parts.get)
        return (f"a mission on the {nx}x{ny} grid needs about {_gib(need)} ({biggest} "
                f"{_gib(parts[biggest])}) but {_gib(available_bytes)} is available; grids up to "
                f"{side}x{side} at {spacing:g} m spacing fit")
    return None


def available_memory_bytes() -> int:
    """Memory this machine can give a new job now (MemAvailable), else its physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def level_refusal(task_level) -> str | None:
    """``grid_refusal`` of a task level's grid on this machine now: with the belief's
    ``dense_limit`` (params/belief.yaml) and the memory available."""
    dense_limit = load_belief_params(params_file("belief.yaml"))[0].dense_limit
    return grid_refusal(task_level.grid, task_level.spacing, dense_limit, available_memory_bytes(),
                        getattr(task_level, "light_cutoff", None))


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.1f} GiB"

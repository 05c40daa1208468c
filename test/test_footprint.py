"""The mission memory estimate against the arrays a mission really allocates."""
import numpy as np

from lightplace_ros.core.belief.factor_graph import FactorGraphBelief
from lightplace_ros.core.belief.params import FactorGraphParams
from lightplace_ros.core.footprint import DENSE_COPIES, largest_square_grid, mission_peak_bytes
from lightplace_ros.core.light.scenario import prediction_model
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.light.world import World


def test_estimate_matches_the_basis_and_covariance_of_an_obstacle_free_grid():
    world = World(nx=6, ny=5, spacing=0.35)   # no obstacles: every cell free, the estimate's bound
    basis = TransportBasis.build(prediction_model(world), world.cell_centres[world.free_cells])
    belief = FactorGraphBelief(world, FactorGraphParams())
    belief.set_configuration(0, np.zeros(world.free_cells.size))
    parts = mission_peak_bytes((6, 5), 0.35, dense_limit=FactorGraphParams().dense_limit)
    assert parts["transport basis"] == basis.maps.nbytes
    assert parts["belief"] == DENSE_COPIES * belief.joint_covariance().nbytes


def test_estimate_follows_the_coarser_lattice_of_a_large_grid(monkeypatch):
    """Past the basis budget the lattice is half a cell (40x40: 81 x 81 nodes, not 281 x 281),
    and the estimate is the basis then built: here a small grid made "large" by a tiny budget."""
    from lightplace_ros.core.light import transport
    assert mission_peak_bytes((40, 40), 0.35, 4000)["transport basis"] == 81 * 81 * 1600 * 8
    assert transport.lattice_spacing_for(13, 13, 0.35) == 0.05
    monkeypatch.setattr(transport, "BASIS_BUDGET_BYTES", 2**16)
    world = World(nx=6, ny=5, spacing=0.35)
    basis = TransportBasis.build(prediction_model(world), world.cell_centres[world.free_cells])
    assert basis.xs.size == 13 and np.allclose(np.diff(basis.xs), 0.175)
    assert mission_peak_bytes((6, 5), 0.35, 4000)["transport basis"] == basis.maps.nbytes


def test_largest_square_grid_is_the_last_that_fits():
    budget = 4 * 2**30
    side = largest_square_grid(budget, 0.35, dense_limit=4000)
    assert sum(mission_peak_bytes((side, side), 0.35, 4000).values()) <= budget
    assert sum(mission_peak_bytes((side + 1, side + 1), 0.35, 4000).values()) > budget
    assert 13 < side < 100


def test_grids_beyond_the_memory_are_refused_with_the_grids_that_fit():
    """Beyond the dense limit the sparse belief runs: only memory refuses a grid."""
    from lightplace_ros.core.footprint import grid_refusal, largest_dense_side

    assert largest_dense_side(4000) == 44 and 2 * 44 * 44 <= 4000 < 2 * 45 * 45
    assert grid_refusal((40, 40), 0.35, 4000, 64 * 2**30) is None
    assert grid_refusal((80, 80), 0.35, 4000, 64 * 2**30) is None
    assert grid_refusal((100, 100), 0.35, 4000, 24 * 2**30, light_cutoff=10.0) is None
    why = grid_refusal((100, 100), 0.35, 4000, 2**30, light_cutoff=10.0)
    assert "100x100" in why and "is available" in why
    why = grid_refusal((40, 40), 0.35, 4000, 2**20)
    assert "is available" in why and "grids up to 1x1" in why


def test_sparse_belief_estimate_covers_its_arrays():
    """Beyond the dense limit the belief term is the sparse one (nothing n^2), and it covers the
    arrays a sparse belief holds after a configuration, measurements and a set of rows."""
    from lightplace_ros.core.belief.sparse_posterior import sparse_belief_bytes
    from lightplace_ros.core.footprint import MEASUREMENTS, REACH_ROWS

    nx, ny, k, rows = 30, 24, 40, 120
    world = World(nx=nx, ny=ny, spacing=0.35)
    n = nx * ny
    for mode in ("paper", "exact"):
        belief = FactorGraphBelief(world, FactorGraphParams(mode=mode, dense_limit=0))
        rng = np.random.default_rng(0)
        for config in range(2):
            belief.set_configuration(config, rng.uniform(0, 300, n))
            for cell in rng.choice(n, k):
                belief.add_measurement(int(cell), 50.0)
        held = belief._sparse.nbytes() + belief.covariance_rows(np.arange(rows)).nbytes
        assert held <= sparse_belief_bytes(nx, ny, k, rows)
    parts = mission_peak_bytes((100, 100), 0.35, 4000, light_cutoff=10.0)
    assert parts["belief"] == sparse_belief_bytes(100, 100, MEASUREMENTS, REACH_ROWS)
    assert parts["belief"] < 2**30 < (2 * 100 * 100) ** 2 * 8     # less than one dense joint



def test_estimate_bounds_the_measured_peak_of_a_small_cutoff_mission(tmp_path):
    """The estimate against a real peak (VmHWM of a fresh process; not ru_maxrss, which a
    child inherits from a big parent across exec, as from a pytest-xdist worker): a 3-step
    baseline mission on a 20x20 warehouse (cut-off light model, residual GP, the Nelder-Mead
    lattice and margin table) stays below it, and it is not 10x the peak either."""
    import json
    import subprocess
    import sys

    from lightplace_ros.core.light import warehouse
    level = tmp_path / "warehouse20.yaml"
    level.write_text(warehouse.level_text(20))
    code = ("import json, sys\n"
            "from lightplace_ros.bench import peak_rss_bytes\n"
            "from lightplace_ros.core.mission import MissionSettings, run_mission\n"
            "run_mission(MissionSettings.for_system('baseline', level=sys.argv[1], steps=3))\n"
            "print(json.dumps(peak_rss_bytes()))\n")
    done = subprocess.run([sys.executable, "-c", code, str(level)], capture_output=True,
                          text=True, timeout=600, check=True)
    peak = json.loads(done.stdout.strip().splitlines()[-1])
    estimate = sum(mission_peak_bytes((20, 20), 0.35, 4000, light_cutoff=10.0).values())
    assert peak <= estimate < 10 * peak

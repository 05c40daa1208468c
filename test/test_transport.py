"""Transport basis: interpolation against the exact model."""
import numpy as np
import pytest

from lightplace_ros.core.light.lighting import LightConfiguration, LightModel
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.light.world import Box, World


def test_basis_matches_model_at_nodes_and_nearby():
    world = World(obstacles=(Box(2.0, 2.0, 0.4, 0.4),))
    model = LightModel(world, 1)
    points = world.cell_centres[world.free_cells]
    basis = TransportBasis.build(model, points, lattice_spacing=0.1)
    node = np.array([[basis.xs[3], basis.ys[9]]])
    np.testing.assert_allclose(basis.unit_maps(node), model.unit_maps(node, points), rtol=1e-12)
    config = LightConfiguration([[0.7, 0.8], [3.9, 3.3]], [1.0, 0.4])
    np.testing.assert_allclose(basis.intensity(config), config.brightness @ basis.unit_maps(config.positions))
    far_from_shadows = LightConfiguration([[0.2, 0.2]], [1.0])
    exact = model.intensity(far_from_shadows, points)
    assert np.abs(basis.intensity(far_from_shadows) - exact).mean() / exact.mean() < 0.05


def test_nodes_inside_obstacles_do_not_darken_neighbours():
    world = World(obstacles=(Box(2.0, 2.0, 0.5, 0.5),))
    model = LightModel(world, 0)
    points = np.array([[0.3, 0.6]])
    basis = TransportBasis.build(model, points, lattice_spacing=0.2)
    assert not basis.valid.all()
    beside_wall = np.array([[2.0, 1.48]])    # just below the box; two of its nodes are inside
    got = basis.unit_maps(beside_wall)[0, 0]
    exact = model.unit_maps(beside_wall, points)[0, 0]
    assert got > 0.8 * exact


def test_position_with_only_invalid_nodes_falls_back_to_exact():
    world = World(obstacles=(Box(1.0, 2.0, 0.99, 0.5), Box(3.01, 2.0, 1.0, 0.5)))  # 2 cm gap at x = 2
    model = LightModel(world, 1)
    points = world.cell_centres[world.free_cells]
    basis = TransportBasis.build(model, points, lattice_spacing=0.5)
    gap = np.array([[2.0, 2.0]])
    np.testing.assert_allclose(basis.unit_maps(gap), model.unit_maps(gap, points))


@pytest.mark.parametrize("norm", ["l1", "l2"])
def test_objective_kernel_is_bit_identical_to_objective(norm):
    """The preallocated Nelder-Mead kernel gives PlacementProblem.objective to the last bit,
    also for lights on lattice nodes, next to / inside obstacles (orphan fallback)."""
    from lightplace_ros.core.decision.placement_problem import PlacementProblem
    world = World(nx=6, ny=6, spacing=0.4, obstacles=(Box(1.2, 1.2, 0.3, 0.2),))
    free = world.cell_centres[world.free_cells]
    basis = TransportBasis.build(LightModel(world), free, lattice_spacing=0.2)
    rng = np.random.default_rng(3)
    problem = PlacementProblem(world, rng.uniform(0, 50, free.shape[0]), basis, 0.02, norm=norm)
    kernel = problem.objective_function(4)
    assert basis._blend(np.array([[1.2, 1.2]]))[2].all()
    for trial in range(300):
        p = rng.uniform(0, world.width, (4, 2))
        if trial % 3 == 0:
            p[:2] = basis.xs[rng.integers(0, basis.xs.size, (2, 2))]   # on lattice nodes
        if trial % 7 == 0:
            p[0] = (1.2, 1.2)      # all four surrounding nodes inside the box: orphan
        b = rng.uniform(size=4)
        assert kernel(p, b) == problem.objective(p, b)


def test_in_obstacle_matches_sdf():
    from lightplace_ros.core.light.world import Circle
    world = World(obstacles=(Box(1.0, 1.0, 0.3, 0.2), Circle(3.0, 3.0, 0.4), Box(2.0, 3.5, 0.1, 0.5)))
    rng = np.random.default_rng(0)
    corners = np.array([[0.7, 0.8], [1.3, 1.2], [2.1, 3.0], [3.4, 3.0], [1.0, 1.2 + 1e-15]])
    points = np.vstack([rng.uniform(-0.5, 5.0, (5000, 2)), corners])
    assert np.array_equal(world.in_obstacle(points), world.sdf(points) <= 0.0)
    assert np.array_equal(world.in_obstacle(points[:5000].reshape(50, -1, 2)),
                          world.sdf(points[:5000].reshape(50, -1, 2)) <= 0.0)

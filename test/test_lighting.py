"""Light model against closed forms (inverse square, shadows, image sources)."""
import numpy as np
import pytest

from lightplace_ros.core.light.lighting import LightConfiguration, LightingError, LightModel
from lightplace_ros.core.light.world import Box, World

P = 100.0
CLIP = 0.316


def closed_form(light, points, gain=1.0):
    d = np.maximum(np.linalg.norm(points - light, axis=1), CLIP)
    return P * gain / d**2


def cluttered_world():
    return World(obstacles=(Box(1.0, 1.2, 0.3, 0.2), Box(3.0, 3.1, 0.25, 0.35), Box(2.2, 2.0, 0.2, 0.2),
                            Box(3.6, 1.0, 0.3, 0.15)))


def test_free_space_single_light_is_inverse_square():
    world = World()
    light = np.array([1.3, 2.9])
    for k in (0, 1, 5):
        got = LightModel(world, k).intensity(LightConfiguration([light], [0.7]), world.cell_centres)
        np.testing.assert_allclose(got, 0.7 * closed_form(light, world.cell_centres), rtol=0.02)


def test_two_lights_sum():
    world = cluttered_world()
    lights = np.array([[0.3, 0.4], [2.6, 3.9]])
    model = LightModel(world, 2)
    both = model.intensity(LightConfiguration(lights, [1.0, 0.5]), world.cell_centres)
    alone = [model.intensity(LightConfiguration(lights[i:i + 1], [b]), world.cell_centres)
             for i, b in enumerate((1.0, 0.5))]
    np.testing.assert_allclose(both, alone[0] + alone[1], rtol=1e-12)


def test_direct_light_zero_behind_box():
    world = World(obstacles=(Box(2.0, 2.0, 0.5, 0.5),))
    got = LightModel(world, 0).unit_maps([[0.5, 2.0]], [[3.0, 2.0], [3.5, 2.1], [2.0, 0.5]])[0]
    assert got[0] == 0.0 and got[1] == 0.0
    assert got[2] == pytest.approx(closed_form(np.array([0.5, 2.0]), np.array([[2.0, 0.5]]))[0])


def test_mirror_path_matches_image_source():
    # a tall mirror wall at x = 2.4 (reflectivity 0.3); a blocker hides the cells from the light
    world = World(obstacles=(Box(2.5, 2.0, 0.1, 2.0, reflectivity=0.3), Box(1.0, 2.0, 0.6, 0.1)))
    light = np.array([1.0, 1.0])
    points = np.array([[1.0, 3.0], [0.7, 3.5], [1.6, 2.6], [2.0, 3.0]])
    assert np.all(LightModel(world, 0).unit_maps([light], points) == 0.0)
    image = np.array([2 * 2.4 - light[0], light[1]])
    got = LightModel(world, 1).unit_maps([light], points)[0]
    np.testing.assert_allclose(got, closed_form(image, points, gain=0.3), rtol=1e-9)


@pytest.mark.parametrize("n_rays", [244, 256])
def test_mirror_light_on_the_line_through_the_images(n_rays):
    # mirrors at x = 0.2 and x = 2.4; points level with the light between them sit at angle
    # +-pi from the right image, where rounding lands on either end of the wedge range (with 244
    # rays one wedge beyond -pi), and at angle 0 from the left image. Each point must get the
    # direct light plus both image sources' light.
    world = World(obstacles=(Box(0.15, 2.0, 0.05, 2.0, reflectivity=0.5),
                             Box(2.5, 2.0, 0.1, 2.0, reflectivity=0.3)))
    light = np.array([1.0, 2.0])
    level = 2.0 + np.arange(-4, 5) * np.spacing(2.0)
    points = np.array([[x, y] for x in (0.3, 0.6, 1.8) for y in level])
    got = LightModel(world, 1, n_rays=n_rays).unit_maps([light], points)[0]
    want = (closed_form(light, points) + closed_form(np.array([3.8, 2.0]), points, gain=0.3)
            + closed_form(np.array([-0.6, 2.0]), points, gain=0.5))
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_more_reflections_never_darker():
    world = cluttered_world()
    config = LightConfiguration([[0.4, 2.2], [2.9, 0.5], [4.2, 4.2]], [1.0, 0.6, 0.3])
    maps = [LightModel(world, k).intensity(config, world.cell_centres) for k in (0, 1, 5)]
    assert np.all(maps[2] >= maps[1]) and np.all(maps[1] >= maps[0]) and np.all(maps[0] >= 0)
    assert maps[1].sum() > maps[0].sum()


def test_stable_when_ray_count_doubles():
    world = cluttered_world()
    config = LightConfiguration([[0.4, 2.2], [2.9, 0.5]], [1.0, 1.0])
    points = world.cell_centres[world.free_cells]
    coarse, fine = (LightModel(world, 5, n_rays=n).intensity(config, points) for n in (256, 512))
    assert np.abs(coarse - fine).mean() / fine.mean() < 0.01
    assert np.quantile(np.abs(coarse - fine), 0.95) / fine.mean() < 0.05


def test_point_independent_of_other_query_points():
    world = cluttered_world()
    model = LightModel(world, 5)
    lights = np.array([[0.4, 2.2], [2.9, 0.5]])
    everything = model.unit_maps(lights, world.cell_centres)
    for cell in (0, 40, 100, 168):
        alone = model.unit_maps(lights, world.cell_centres[cell:cell + 1])
        np.testing.assert_allclose(alone[:, 0], everything[:, cell], rtol=1e-12)


def test_reflective_walls_add_light():
    open_world, walled = World(), World(reflective_walls=True, wall_reflectivity=0.5)
    config = LightConfiguration([[1.0, 1.0]], [1.0])
    a = LightModel(open_world, 1).intensity(config, open_world.cell_centres)
    b = LightModel(walled, 1).intensity(config, walled.cell_centres)
    assert np.all(b >= a) and b.sum() > 1.05 * a.sum()


@pytest.mark.parametrize("positions, brightness, message", [
    ([[2.0, 2.0]], [0.5], "inside an obstacle"),
    ([[5.0, 1.0]], [0.5], "outside the workspace"),
    ([[1.0, 1.0]], [1.5], r"outside \[0, 1\]"),
    ([[1.0, 1.0]], [-0.1], r"outside \[0, 1\]"),
])
def test_validate_rejects_bad_lights(positions, brightness, message):
    world = World(obstacles=(Box(2.0, 2.0, 0.3, 0.3),))
    with pytest.raises(LightingError, match=message):
        LightConfiguration(positions, brightness).validate(world)


def test_malformed_configurations_raise():
    with pytest.raises(LightingError, match="shape"):
        LightConfiguration([1.0, 2.0, 3.0], [1.0])
    with pytest.raises(LightingError, match="brightness values"):
        LightConfiguration([[1.0, 2.0]], [1.0, 0.5])
    with pytest.raises(LightingError, match="finite"):
        LightConfiguration([[np.nan, 2.0]], [1.0])
    with pytest.raises(LightingError, match="n_rays"):
        LightModel(World(), n_rays=7)
    assert LightConfiguration([[1.0, 1.0]], [0.5]).validate(World()).n_lights == 1


def test_ray_cast_fans_equals_ray_cast():
    """The angular culling of shared-origin rays changes nothing: same distances, normals,
    reflectivities bit for bit, also for sources on a box edge and inside a box."""
    from lightplace_ros.core.light.scenario import make_scenario
    world = make_scenario("C", 2, 0).world
    rng = np.random.default_rng(1)
    box = world.obstacles[0]
    sources = np.vstack([rng.uniform(0, world.width, (20, 2)), [[box.cx - box.half_w, box.cy]],
                         [[box.cx, box.cy]]])
    fan = np.repeat(np.arange(len(sources)), 300)
    angles = rng.uniform(-np.pi, np.pi, fan.size)
    angles[:4] = (0.0, np.pi / 2, np.pi, -np.pi / 2)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    dirs[:4] = ((1, 0), (0, 1), (-1, 0), (0, -1))
    for a, b in zip(world.ray_cast(sources[fan], dirs), world.ray_cast_fans(sources, fan, dirs)):
        assert np.array_equal(a, b)
    t_only, no_normal, no_refl = world.ray_cast_fans(sources, fan, dirs, distances_only=True)
    assert np.array_equal(t_only, world.ray_cast(sources[fan], dirs)[0])
    assert no_normal is None and no_refl is None


def _move_graph_per_edge(world):
    """The move graph as the per-move definition states it: both cells free and
    ``line_of_sight`` between their centres, one segment at a time."""
    from lightplace_ros.core.light.world import MOVES
    graph = []
    for cell in range(world.n_cells):
        col, row = world.col_row(cell)
        reachable = []
        for dc, dr in MOVES:
            c, r = col + dc, row + dr
            if world.free_mask[cell] and 0 <= c < world.nx and 0 <= r < world.ny:
                other = world.cell_of(c, r)
                if world.free_mask[other] and world.line_of_sight(world.cell_centres[cell],
                                                                  world.cell_centres[other]):
                    reachable.append(other)
        graph.append(tuple(reachable))
    return tuple(graph)


def test_move_graph_equals_per_edge_line_of_sight():
    """The vectorised move graph gives the per-move graph exactly, on random worlds of boxes
    and circles, with obstacle edges placed on cell-centre lines (touching segments) and
    between two cell centres (a free-free move blocked by a thin wall)."""
    from lightplace_ros.core.light.world import Circle
    rng = np.random.default_rng(7)
    s = 0.35
    for trial in range(12):
        nx, ny = rng.integers(3, 15, size=2)
        obstacles = []
        for _ in range(rng.integers(1, 9)):
            cx, cy = rng.uniform(0, nx * s), rng.uniform(0, ny * s)
            if rng.uniform() < 0.5:
                hw, hh = rng.uniform(0.02, 0.5, size=2)
                if trial % 3 == 0:   # an edge exactly on a line of cell centres
                    cy = (rng.integers(0, ny) + 0.5) * s + hh
                if trial % 3 == 1:   # a thin wall between two centres
                    cx, hw = (rng.integers(0, nx) + 1.0) * s, 0.01
                obstacles.append(Box(float(cx), float(cy), float(hw), float(hh)))
            else:
                obstacles.append(Circle(float(cx), float(cy), float(rng.uniform(0.05, 0.6))))
        world = World(nx=int(nx), ny=int(ny), spacing=s, obstacles=tuple(obstacles))
        expected = _move_graph_per_edge(world)
        assert world.move_graph == expected
        assert any(len(m) < 4 for m, free in zip(expected, world.free_mask) if free)


def test_wedge_culling_changes_nothing(monkeypatch):
    """Culling (virtual source, point) pairs by tile leaves every unit map bit-identical to
    the lookup over the full product, on random worlds of boxes and discs, open and
    reflective walls, 1-5 reflections, query points inside and outside the workspace."""
    from lightplace_ros.core.light import lighting
    from lightplace_ros.core.light.world import Circle
    rng = np.random.default_rng(11)
    cases = []
    for trial in range(16):
        nx, ny = (int(v) for v in rng.integers(3, 14, 2))
        obstacles = []
        for _ in range(rng.integers(0, 10)):
            cx, cy = float(rng.uniform(0, nx * 0.35)), float(rng.uniform(0, ny * 0.35))
            if trial % 2 or rng.uniform() < 0.7:
                obstacles.append(Box(cx, cy, *(float(v) for v in rng.uniform(0.05, 0.5, 2)),
                                     reflectivity=float(rng.uniform(0.1, 0.9))))
            else:
                obstacles.append(Circle(cx, cy, float(rng.uniform(0.05, 0.5))))
        world = World(nx=nx, ny=ny, obstacles=tuple(obstacles), reflective_walls=trial % 3 == 0)
        model = LightModel(world, int(rng.integers(1, 6)), n_rays=int(rng.choice([8, 64, 256])))
        lights = rng.uniform(0, (world.width, world.height), (int(rng.integers(1, 6)), 2))
        points = np.vstack([rng.uniform(-0.2, (world.width + 0.2, world.height + 0.2), (200, 2)),
                            world.cell_centres, lights[:1]])
        cases.append((model, lights, points, model.unit_maps(lights, points)))

    def every_pair(tiles, head_source, *_):
        n_points = tiles.members.size
        yield (np.repeat(np.arange(head_source.shape[0]), n_points),
               np.tile(np.arange(n_points), head_source.shape[0]))

    monkeypatch.setattr(lighting, "_wedge_candidates", every_pair)
    for model, lights, points, culled in cases:
        assert np.array_equal(culled, model.unit_maps(lights, points))

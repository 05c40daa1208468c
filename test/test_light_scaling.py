"""Issue 34's light side: the cut-off light model against the exact one, the warehouse levels,
and the large-map placer against brute force (small cases only: every test here is cheap)."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from lightplace_ros.core.decision import placement_search
from lightplace_ros.core.decision.placement import PlacementParams, place_lights
from lightplace_ros.core.decision.placement_problem import optimal_brightness, small_l2_brightness
from lightplace_ros.core.light import warehouse
from lightplace_ros.core.light.lighting import LightConfiguration, LightModel
from lightplace_ros.core.light.local_maps import CutoffLattice, CutoffMaps, cells_within
from lightplace_ros.core.light.scenario import LEVEL_DIR, ScenarioError, TaskLevel, load_level
from lightplace_ros.core.light.world import Box, World

P, CLIP = 100.0, 0.316


def _points(world: World) -> np.ndarray:
    return world.cell_centres[world.free_cells]


def test_cutoff_single_light_is_the_inverse_square_law_within_the_radius():
    world = World(nx=20, ny=20, spacing=0.35)
    points, light, radius = _points(world), np.array([[2.0, 3.1]]), 2.5
    model = LightModel(world, n_reflections=0, intensity_constant=P, clip_distance=CLIP,
                       cutoff=radius)
    got = model.unit_maps(light, points)[0]
    d = np.linalg.norm(points - light, axis=1)
    closed = P / np.maximum(d, CLIP) ** 2
    np.testing.assert_allclose(got[d <= radius], closed[d <= radius], rtol=1e-12)
    assert np.all(got[d > radius] == 0.0)
    # the stated error: at most P b / R^2 per cell beyond the radius
    assert np.max(closed[d > radius]) <= P / radius ** 2


@pytest.mark.parametrize("reflections", [1, 5])
def test_cutoff_matches_the_exact_model_within_the_radius_with_obstacles(reflections):
    boxes = (Box(1.5, 1.5, 0.3, 0.6), Box(3.2, 2.4, 0.5, 0.2), Box(2.0, 3.6, 0.25, 0.25))
    world = World(nx=13, ny=13, spacing=0.35, obstacles=boxes)
    points = _points(world)
    lights = np.array([[0.6, 0.7], [2.6, 1.1], [3.9, 3.9], [0.5, 4.0]])
    radius = 2.0
    exact = LightModel(world, reflections, P, CLIP).unit_maps(lights, points)
    cut = LightModel(world, reflections, P, CLIP, cutoff=radius)
    got = cut.unit_maps(lights, points)
    within = np.linalg.norm(points[None] - lights[:, None], axis=2) <= radius
    # within R only light that travelled farther than R differs (bounces off a box wholly
    # beyond R are left out): each such path carries at most 0.35 P / R^2
    assert np.max(np.abs(got[within] - exact[within])) <= 0.35 * P / radius ** 2
    assert np.all(got[~within] == 0.0)
    # a cut-off past the whole room keeps every box in every window: the exact model
    whole = LightModel(world, reflections, P, CLIP, cutoff=7.0).unit_maps(lights, points)
    np.testing.assert_allclose(whole, exact, rtol=1e-12, atol=0.0)
    # beyond the radius the direct light alone is below P / R^2; with the bounces the exact
    # model stays within (1 + 0.35 per bounce and face seen) of that: here below 2 P / R^2
    assert np.max(exact[~within]) <= 2 * P / radius ** 2
    # cached maps come back unchanged, in any order and mix of cached and new positions
    again = cut.unit_maps(np.vstack([lights[::-1], [[1.0, 2.9]]]), points)
    np.testing.assert_array_equal(again[:4], got[::-1])
    config = LightConfiguration(lights, np.array([0.2, 1.0, 0.5, 0.7]))
    np.testing.assert_allclose(cut.intensity(config, points), config.brightness @ got, rtol=1e-12)


def test_cutoff_must_be_positive_and_a_level_cutoff_above_the_spacing():
    with pytest.raises(ValueError, match="cutoff"):
        LightModel(World(), cutoff=0.0)
    with pytest.raises(ScenarioError, match="light_cutoff"):
        TaskLevel("x", 0, 1, 1, 1, light_cutoff=0.2)


@pytest.mark.parametrize("side", [57, 100])
def test_warehouse_level_files_follow_the_rule(side):
    path = LEVEL_DIR / f"warehouse{side}.yaml"
    assert path.read_text() == warehouse.level_text(side)
    level = load_level(f"warehouse{side}")
    assert level.grid == (side, side) and level.spacing == 0.35 and level.light_cutoff == 10.0
    lights = np.array(level.target_lights)
    k = round(side * 0.35 / warehouse.LIGHT_PITCH)
    assert len(lights) == k * k == level.n_configured_lights
    nearest = np.sort(np.linalg.norm(lights[:, None] - lights[None], axis=2), axis=1)[:, 1]
    assert nearest.min() >= 3.0                                  # several metres apart
    np.testing.assert_allclose(np.diff(np.unique(lights[:, 1])), side * 0.35 / k)  # rows 5 m
    racks = level.obstacles
    assert len(racks) == len(warehouse.racks(side)) >= 8
    assert all(r.half_h / r.half_w >= 5 for r in racks)          # long, not squares
    assert 2 <= level.n_unknown_lights <= 10 and level.unknown_brightness == 0.5


def test_warehouse_counts_grow_like_a_hall():
    counts = {s: (len(warehouse.racks(s)), len(warehouse.target_lights(s))) for s in (57, 100, 150)}
    assert counts == {57: (8, 16), 100: (24, 49), 150: (52, 100)}
    # warehouse40 (level A per area) stays as it was
    assert load_level("warehouse40").n_configured_lights == 95


def test_small_normal_equations_give_the_bounded_least_squares_minimiser():
    rng = np.random.default_rng(3)
    maps = rng.uniform(0, 5, size=(6, 300))
    target = np.array([0.3, 1.4, 0.0, 0.8, -0.2, 0.5]) @ maps + rng.normal(0, 0.1, 300)
    b_big, e_big = optimal_brightness(maps, target, "l2")
    b_small, e_small = small_l2_brightness(maps, target)
    np.testing.assert_allclose(b_small, b_big, atol=1e-9)
    assert e_small == pytest.approx(e_big, rel=1e-9)


@pytest.mark.parametrize("lazy_gram", [True, False])
@pytest.mark.parametrize("fixed", [None, 1.0])
def test_large_map_placer_finds_the_brute_force_optimum(monkeypatch, fixed, lazy_gram):
    """A 6x6 room on the cut-off path (0.7 m candidates: 9 of them, held sparse), two lights,
    the target made by two candidates: brute force over every pair is 0 there; so is the
    placer, with its lazy Gram (forced on) and without."""
    if lazy_gram:
        monkeypatch.setattr(placement_search, "GRAM_MIN_ENTRIES", 0)
    world = World(nx=6, ny=6, spacing=0.35)
    maps = CutoffMaps(LightModel(world, 1, P, CLIP, cutoff=1.2), _points(world))
    xs = np.arange(0.35, 2.1, 0.7)
    candidates = np.stack(np.meshgrid(xs, xs), axis=-1).reshape(-1, 2)
    brightness = np.array([1.0, 1.0]) if fixed else np.array([0.6, 1.0])
    chosen = candidates[[1, 6]]
    target = brightness @ maps.unit_maps(chosen)
    unit = maps.unit_maps(candidates)
    brute = min(float(np.sum((target - brightness @ unit[[i, j]]) ** 2))
                for i, j in itertools.product(range(len(candidates)), repeat=2))
    assert brute == 0.0
    result = place_lights(world, target, np.zeros_like(target), 2, maps, mode="improved",
                          rng=np.random.default_rng(0), fixed_brightness=fixed, objective="l2",
                          params=PlacementParams(large_refine_steps=()))
    assert result.objective <= brute + 1e-9 * float(target @ target)
    got = {tuple(np.round(p, 6)) for p in result.configuration.positions}
    assert got == {tuple(np.round(p, 6)) for p in chosen}


def test_cells_within_bounds_a_cutoff_map():
    world = World(nx=80, ny=80, spacing=0.35)
    model = LightModel(world, 0, P, CLIP, cutoff=4.0)
    m = model.sparse_unit_maps(np.array([[14.0, 14.0]]), _points(world))
    assert m.nnz <= cells_within(4.0, 0.35)


def test_footprint_light_term_of_a_cutoff_level_is_far_below_the_basis():
    from lightplace_ros.core.footprint import light_model_bytes, mission_peak_bytes
    basis = light_model_bytes((100, 100), 0.35)
    cut = light_model_bytes((100, 100), 0.35, 10.0)
    assert basis > 3e9 and cut < 0.6e9
    assert mission_peak_bytes((100, 100), 0.35, 4000, 10.0)["transport basis"] == cut
    assert mission_peak_bytes((13, 13), 0.35, 4000)["transport basis"] == light_model_bytes((13, 13), 0.35)


def test_bench_growth_is_the_least_squares_exponent_and_skips_sizes_that_did_not_run():
    from lightplace_ros.bench.scaling import fitted_exponent, growth_rows
    assert fitted_exponent([100, 200, 400], [3.0, 12.0, 48.0]) == pytest.approx(2.0)
    light = {"free_cells": 100, "predicted": 1.0, "truth": 2.0, "reconf_brightness": 1.0,
             "reconf_positions": 1.0, "first_brightness": 1.0, "peak_bytes": 1.0}
    rows = growth_rows({13: {"light": light, "mission": "refused: ..."},
                        25: {"light": {**light, "free_cells": 400, "predicted": 4.0},
                             "mission": "refused: ..."},
                        40: {"light": "did not finish", "mission": "refused: ..."}})
    by_name = {r.component: r for r in rows}
    assert by_name["scaling: growth of predicted map with n"].seconds == pytest.approx(1.0)
    assert by_name["scaling: growth of truth with n"].seconds == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(by_name["scaling: growth of compute per step with n"].seconds)
    assert all(r.unit == "exponent" for r in rows)


def _lattice_world(reflections: int = 1):
    boxes = (Box(1.0, 1.2, 0.3, 0.5), Box(2.2, 2.1, 0.3, 0.2))
    world = World(nx=8, ny=8, spacing=0.35, obstacles=boxes)
    return world, CutoffMaps(LightModel(world, reflections, P, CLIP, cutoff=1.2), _points(world))


def test_nelder_mead_lattice_is_the_transport_basis_of_the_cutoff_model():
    """CutoffLattice (Nelder-Mead's maps on a cut-off level) is a transport basis of the
    cut-off model built on demand: the same blend of the same node maps, whatever was asked
    before."""
    from lightplace_ros.core.light.transport import TransportBasis
    world, maps = _lattice_world()
    lattice = CutoffLattice(maps, 0.175)
    # chunk=1: every node alone, as the lattice computes them (a cut-off map computed with
    # other lights of its 2 m tile may hold bounces off boxes beyond the cut-off)
    basis = TransportBasis.build(maps.model, maps.points, lattice_spacing=0.175, chunk=1)
    rng = np.random.default_rng(4)
    lights = rng.uniform(0.2, 2.6, size=(5, 2))
    lights = lights[~world.in_obstacle(lights)]
    brightness = rng.uniform(size=len(lights))
    got = lattice.combined(lights, brightness)
    np.testing.assert_allclose(got, basis.combined(lights, brightness), rtol=1e-12, atol=1e-12)
    assert 0 < lattice.computed <= 4 * len(lights)
    fresh = CutoffLattice(maps, 0.175)
    fresh.combined(lights[::-1] + 0.2, brightness)      # other nodes first
    np.testing.assert_array_equal(fresh.combined(lights, brightness), got)
    np.testing.assert_allclose(lattice.unit_maps(lights[:2])[1], basis.unit_maps(lights[1:2])[0],
                               rtol=1e-12, atol=1e-12)


def test_nelder_mead_on_a_cutoff_level_keeps_its_budget_per_light():
    """On a cut-off level the paper's Nelder-Mead reads the lattice and stops after
    ``nm_large_evaluations_per_light`` evaluations per light, shared by its cold starts."""
    world, maps = _lattice_world(reflections=0)
    target = maps.combined(np.array([[0.5, 0.5], [2.4, 2.5]]), np.array([0.8, 0.5]))
    params = PlacementParams(nm_large_evaluations_per_light=30)
    for fixed, initial in ((None, None), (1.0, None),
                           (None, LightConfiguration(np.array([[0.5, 2.2], [2.2, 0.5]]),
                                                     np.array([0.5, 0.5])))):
        result = place_lights(world, target, np.zeros_like(target), 2, maps, mode="nelder-mead",
                              rng=np.random.default_rng(0), params=params, objective="l2",
                              fixed_brightness=fixed, initial=initial)
        assert 0 < result.evaluations <= 30 * 2
        result.configuration.validate(world)
        if fixed:
            assert np.all(result.configuration.brightness == 1.0)
    assert maps.lattice() is maps.lattice() and maps.lattice().computed > 0


def test_obstacle_clearance_with_a_limit_is_exact_up_to_it():
    """The culled clearance (millions of 2 cm cells on a large map) equals the full one
    wherever that is <= the limit, and stays above the limit elsewhere."""
    from lightplace_ros.core.decision.placement_problem import ObstacleClearance
    from lightplace_ros.core.light.world import Circle
    world = World(nx=30, ny=20, spacing=0.35,
                  obstacles=(Box(2.0, 2.0, 0.5, 1.0), Box(6.0, 3.0, 1.2, 0.3), Circle(8.5, 5.0, 0.4)))
    clearance = ObstacleClearance(world)
    x0, y0, x1, y1 = world.bounds
    xs, ys = np.arange(x0, x1, 0.02), np.arange(y0, y1, 0.02)
    points = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    assert len(points) > ObstacleClearance.CHUNK
    full = clearance._dense(points)
    for limit in (0.05, 0.4):
        got = clearance(points, limit)
        near = full <= limit
        np.testing.assert_array_equal(got[near], full[near])
        assert np.all(got[~near] > limit)
    np.testing.assert_array_equal(clearance(points), full)


def test_a_dark_cell_reads_zero_plus_noise_never_below_zero():
    """A cut-off hall leaves cells dark (light beyond 10 m is not modelled): the simulated
    sensor reads them as a lux sensor does, never below 0 (the belief refuses a negative
    reading; a 150x150 baseline mission stopped on one), and a lit cell reads as before."""
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.core.light.simulated_environment import SimulatedEnvironment
    scenario = make_scenario("A", 1, 0)
    env = SimulatedEnvironment(scenario, 1.0, np.random.default_rng(5))
    free = scenario.world.free_cells
    env._true_total = np.where(np.arange(free.size) % 2, 0.0, 300.0)
    twin = np.random.default_rng(5)
    for k in range(40):
        value, noise = env.measure(int(free[k])), twin.standard_normal()
        assert value == (max(0.0, noise) if k % 2 else 300.0 + noise)


def test_a_cutoff_map_does_not_depend_on_the_lights_computed_with_it():
    """Two lights of one 2 m tile, a box within the pair's window but beyond the first light's
    own square: the first light's map is the same computed alone or with the other (it was
    not: the pair's window model held the box, and light bounced off it came back)."""
    world = World(nx=20, ny=10, spacing=0.35, obstacles=(Box(0.45, 1.7, 0.2, 0.6),))
    model = LightModel(world, 1, P, CLIP, cutoff=2.0)
    points = _points(world)
    a, b = np.array([[3.9, 1.7]]), np.array([[2.1, 1.7]])
    alone = model._compute_windows(a, points)[a[0].tobytes()]
    paired = model._compute_windows(np.vstack([a, b]), points)[a[0].tobytes()]
    np.testing.assert_array_equal(alone[0], paired[0])
    np.testing.assert_array_equal(alone[1], paired[1])

"""Placement (paper eq. 1): exact sub-problems, recovery of known lights, constraints, seeding.

All cases use a free-space inverse-square provider written here (P / max(d, 0.316)^2), so the
placer is tested independently of the light model and the transport basis.
"""
from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.decision.placement import (PlacementError, PlacementParams, load_placement_params,
                                           place_lights)
from lightplace_ros.core.decision.placement_problem import (ObstacleClearance, best_single_light,
                                                   optimal_brightness)
from lightplace_ros.core.light.world import Box, Circle, World

P = 3070.811


class FreeSpaceMaps:
    """Unit maps of unshadowed inverse-square lights at the free cells of a world."""

    def __init__(self, world: World):
        self.points = world.cell_centres[world.free_cells]
        self.calls = 0

    def unit_maps(self, positions: np.ndarray) -> np.ndarray:
        self.calls += 1
        d2 = np.sum((np.asarray(positions)[:, None, :] - self.points) ** 2, axis=-1)
        return P / np.maximum(d2, 0.316 ** 2)


def known_lights_case(world: World, k: int, seed: int):
    """A desired map made by k random lights at valid positions, and those lights."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.bounds
    positions = []
    while len(positions) < k:
        p = rng.uniform((x0 + 0.2, y0 + 0.2), (x1 - 0.2, y1 - 0.2))
        if world.sdf(p[None])[0] > 0.2:
            positions.append(p)
    brightness = rng.uniform(0.3, 1.0, k)
    maps = FreeSpaceMaps(world)
    return maps, brightness @ maps.unit_maps(np.array(positions))


def assert_valid(world: World, config: LightConfiguration, margin: float) -> None:
    config.validate(world)
    x0, y0, x1, y1 = world.bounds
    p = config.positions
    assert np.all(p >= (x0 + margin - 1e-12, y0 + margin - 1e-12))
    assert np.all(p <= (x1 - margin + 1e-12, y1 - margin + 1e-12))
    assert np.all(world.sdf(p) > margin)
    assert np.all((config.brightness >= 0) & (config.brightness <= 1))


OBSTACLE_WORLD = World(obstacles=(Box(1.2, 1.2, 0.3, 0.2), Box(3.3, 1.0, 0.25, 0.35),
                                  Circle(2.3, 3.2, 0.3), Box(0.9, 3.6, 0.2, 0.3)))


def test_defaults_match_yaml():
    assert load_placement_params() == PlacementParams()
    assert {f.name for f in fields(PlacementParams)} >= {"margin", "restarts"}


def test_vectorised_clearance_matches_world_sdf():
    points = np.random.default_rng(0).uniform(-0.5, 5.0, (500, 2))
    np.testing.assert_allclose(ObstacleClearance(OBSTACLE_WORLD)(points), OBSTACLE_WORLD.sdf(points),
                               atol=1e-12)


def test_lp_brightness_matches_independent_solutions():
    rng = np.random.default_rng(3)
    world = World(nx=5, ny=5)
    maps = FreeSpaceMaps(world).unit_maps(rng.uniform(0, 1.75, (3, 2)))
    target = np.array([0.7, 0.2, 1.3]) @ maps + rng.normal(0, 300, maps.shape[1])
    b, error = optimal_brightness(maps, target)
    # independent check 1: a fine grid over the (convex) problem cannot do better
    grid = np.linspace(0, 1, 41)
    bb = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), -1).reshape(-1, 3)
    brute = np.min(np.sum(np.abs(target - bb @ maps), axis=1))
    assert error <= brute + 1e-9 * brute
    # independent check 2: one light -> exact 1-D minimisation matches LP and weighted median
    one = maps[:1]
    f = lambda x: float(np.sum(np.abs(target - x * one[0])))
    ref = minimize_scalar(f, bounds=(0, 1), method="bounded", options={"xatol": 1e-10})
    b1, e1 = optimal_brightness(one, target)
    bm, em = best_single_light(one, target)
    assert e1 == pytest.approx(ref.fun, rel=1e-7) and em[0] == pytest.approx(ref.fun, rel=1e-7)
    assert b1[0] == pytest.approx(bm[0], abs=1e-6)


def test_least_squares_brightness_matches_independent_solutions():
    """The L2 sub-problems: bounded least squares vs a fine grid, and the one-light projection
    vs an exact 1-D minimisation, including a target that pushes a brightness to a bound."""
    rng = np.random.default_rng(5)
    world = World(nx=5, ny=5)
    maps = FreeSpaceMaps(world).unit_maps(rng.uniform(0, 1.75, (3, 2)))
    for truth in ([0.7, 0.2, 1.3], [0.4, -0.5, 0.9]):
        target = np.array(truth) @ maps + rng.normal(0, 300, maps.shape[1])
        b, error = optimal_brightness(maps, target, "l2")
        assert np.all((b >= 0) & (b <= 1))
        grid = np.linspace(0, 1, 41)
        bb = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), -1).reshape(-1, 3)
        brute = np.min(np.sum((target - bb @ maps) ** 2, axis=1))
        assert error <= brute * (1 + 1e-9)
        for k in range(3):
            one = maps[k:k + 1]
            f = lambda x: float(np.sum((target - x * one[0]) ** 2))  # noqa: E731
            ref = minimize_scalar(f, bounds=(0, 1), method="bounded", options={"xatol": 1e-12})
            bm, em = best_single_light(one, target, norm="l2")
            assert em[0] <= ref.fun * (1 + 1e-12)      # exact, so never worse
            assert em[0] == pytest.approx(ref.fun, rel=1e-7)
            assert bm[0] == pytest.approx(ref.x, abs=1e-4)


def test_l2_placement_recovers_known_lights_and_scores_in_squares():
    """Desired = two known lights: the L2 placer finds a configuration with (near) zero squared
    error, and its reported objective is the sum of squares of what it placed."""
    world = World(nx=8, ny=8)
    maps = FreeSpaceMaps(world)
    desired = np.array([0.8, 0.5]) @ maps.unit_maps(np.array([[0.9, 1.6], [2.1, 0.7]]))
    r = place_lights(world, desired, np.zeros_like(desired), 2, maps, mode="improved",
                     rng=np.random.default_rng(0), objective="l2")
    light = r.configuration.brightness @ maps.unit_maps(r.configuration.positions)
    assert r.objective == pytest.approx(np.sum((desired - light) ** 2), rel=1e-9)
    assert np.sqrt(np.mean((desired - light) ** 2)) < 0.01 * np.sqrt(np.mean(desired ** 2))


def test_nelder_mead_cold_start_keeps_the_best_of_its_starts():
    """From several random starts Nelder-Mead is never worse than from the first alone (the
    first start is the same draw), and it counts the evaluations of every start."""
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    desired = np.ones(3) @ maps.unit_maps(np.array([[1.2, 1.2], [3.3, 1.0], [2.3, 3.2]]))
    one, four = (place_lights(world, desired, np.zeros_like(desired), 3, maps, mode="nelder-mead",
                              rng=np.random.default_rng(2),
                              params=PlacementParams(nm_max_evaluations=3000, nm_cold_starts=k))
                 for k in (1, 4))
    assert four.objective <= one.objective
    assert four.evaluations > one.evaluations


def test_brightness_bounds_are_active_when_needed():
    world = World(nx=4, ny=4)
    maps = FreeSpaceMaps(world).unit_maps(np.array([[0.7, 0.7]]))
    assert optimal_brightness(maps, 3.0 * maps[0])[0][0] == pytest.approx(1.0)
    assert optimal_brightness(maps, -maps[0])[0][0] == pytest.approx(0.0)


def test_improved_recovers_known_lights_without_obstacles():
    world = World()
    for seed in range(2):
        maps, desired = known_lights_case(world, 7, seed)
        r = place_lights(world, desired, np.zeros_like(desired), 7, maps, mode="improved",
                         rng=np.random.default_rng(seed))
        assert r.objective < 0.01 * np.sum(desired), r
        assert r.converged


def test_nelder_mead_reduces_error_and_reports_budget():
    """Nelder-Mead converges (within its budget) to a local optimum: on this case it removes
    more than 70% of the all-off error, short of the ~100% of the improved mode."""
    world = World()
    maps, desired = known_lights_case(world, 5, 1)
    r = place_lights(world, desired, np.zeros_like(desired), 5, maps, mode="nelder-mead",
                     rng=np.random.default_rng(0))
    assert r.objective < 0.3 * np.sum(desired), r
    assert 0 < r.evaluations <= PlacementParams().nm_max_evaluations
    assert r.converged


def test_improved_beats_brute_force_on_one_light():
    """1 light, candidate positions = the placer's own lattice: enumerate lattice x brightness."""
    world = World(nx=6, ny=6, obstacles=(Box(1.0, 1.0, 0.2, 0.2),))
    rng = np.random.default_rng(4)
    maps = FreeSpaceMaps(world)
    desired = 0.6 * maps.unit_maps(np.array([[1.5, 0.4]]))[0] + rng.uniform(0, 800, world.free_cells.size)
    params = PlacementParams(refine_steps=())
    r = place_lights(world, desired, np.zeros_like(desired), 1, maps, mode="improved",
                     rng=np.random.default_rng(0), params=params)
    xs = np.arange(0.175, world.width, 0.35)
    lattice = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)
    lattice = lattice[world.sdf(lattice) > params.margin]
    b = np.linspace(0, 1, 1001)
    errors = np.abs(desired - b[:, None, None] * maps.unit_maps(lattice)[None]).sum(-1)
    assert r.objective <= errors.min() + 1e-6 * errors.min()
    refined = place_lights(world, desired, np.zeros_like(desired), 1, maps, mode="improved",
                           rng=np.random.default_rng(0))
    assert refined.objective <= r.objective


@pytest.mark.parametrize("mode", ["improved", "nelder-mead"])
def test_constraints_hold_with_obstacles(mode):
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    # the desired map wants light in obstacles: target lights at obstacle centres
    desired = np.ones(3) @ maps.unit_maps(np.array([[1.2, 1.2], [3.3, 1.0], [2.3, 3.2]]))
    params = PlacementParams(nm_max_evaluations=5000)
    r = place_lights(world, desired, np.zeros_like(desired), 6, maps, mode=mode,
                     rng=np.random.default_rng(1), params=params)
    assert_valid(world, r.configuration, params.margin)
    assert r.objective == pytest.approx(
        np.sum(np.abs(desired - r.configuration.brightness @ maps.unit_maps(r.configuration.positions))))


def test_initial_placement_and_warm_start():
    """Step 0 is unknown_mean = 0; a warm start from the current configuration never loses."""
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    desired = np.full(world.free_cells.size, 2000.0)
    first = place_lights(world, desired, np.zeros_like(desired), 5, maps, mode="improved",
                         rng=np.random.default_rng(0))
    unknown = np.linspace(0, 800, desired.size)
    again = place_lights(world, desired, unknown, 5, maps, mode="improved",
                         rng=np.random.default_rng(1), initial=first.configuration,
                         params=replace(PlacementParams(), restarts=0))
    stay = np.sum(np.abs(desired - unknown - first.configuration.brightness
                         @ maps.unit_maps(first.configuration.positions)))
    assert again.objective <= stay
    nm = place_lights(world, desired, unknown, 5, maps, mode="nelder-mead",
                      rng=np.random.default_rng(1), initial=first.configuration,
                      params=PlacementParams(nm_max_evaluations=3000))
    assert_valid(world, nm.configuration, PlacementParams().margin)


@pytest.mark.parametrize("mode", ["improved", "nelder-mead"])
def test_same_seed_same_result(mode):
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    desired = np.full(world.free_cells.size, 1500.0)
    params = PlacementParams(nm_max_evaluations=2000)
    a, b = (place_lights(world, desired, np.zeros_like(desired), 4, maps, mode=mode,
                         rng=np.random.default_rng(7), params=params) for _ in range(2))
    np.testing.assert_array_equal(a.configuration.positions, b.configuration.positions)
    np.testing.assert_array_equal(a.configuration.brightness, b.configuration.brightness)
    assert a.objective == b.objective and a.evaluations == b.evaluations


def test_bad_inputs_raise_clear_errors():
    world = World()
    maps = FreeSpaceMaps(world)
    desired = np.ones(world.free_cells.size)
    rng = np.random.default_rng(0)
    with pytest.raises(PlacementError, match="mode"):
        place_lights(world, desired, desired, 2, maps, mode="simplex", rng=rng)
    with pytest.raises(PlacementError, match="n_lights"):
        place_lights(world, desired, desired, 0, maps, mode="improved", rng=rng)
    with pytest.raises(PlacementError, match="desired"):
        place_lights(world, desired[:-1], desired, 2, maps, mode="improved", rng=rng)
    with pytest.raises(PlacementError, match="margin"):
        PlacementParams(margin=-1.0)


# --- lights of fixed brightness (cannot be dimmed) -------------------------------------------

def lattice_of(world: World, params: PlacementParams) -> np.ndarray:
    """The improved placer's candidate lattice, rebuilt here: cell centres clear of obstacles."""
    xs = np.arange(params.candidate_spacing / 2, world.width, params.candidate_spacing)
    ys = np.arange(params.candidate_spacing / 2, world.height, params.candidate_spacing)
    points = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    return points[world.sdf(points) > params.margin]


@pytest.mark.parametrize("seed, dim", [(0, 1.0), (1, 1.0), (2, 1.0), (3, 0.02)])
def test_fixed_brightness_improved_finds_brute_force_optimum(seed, dim):
    """2 lights at b = 0.7 on a 6x6 grid: enumerate every pair of lattice points (a pair may
    share one point) and compare with the placer restricted to the lattice (no refinement).
    With ``dim`` < 1 the target is so dim that any light makes the error worse than all-off;
    both lights must still be placed, where they harm least."""
    world = World(nx=6, ny=6, obstacles=(Box(1.0, 1.0, 0.2, 0.2),))
    rng = np.random.default_rng(seed)
    maps = FreeSpaceMaps(world)
    desired = dim * (0.8 * maps.unit_maps(rng.uniform(0.3, 1.8, (2, 2))).sum(0)
                     + rng.uniform(0, 800, world.free_cells.size))
    unknown = dim * rng.uniform(0, 300, world.free_cells.size)
    params, b = PlacementParams(refine_steps=()), 0.7
    r = place_lights(world, desired, unknown, 2, maps, mode="improved",
                     rng=np.random.default_rng(0), params=params, fixed_brightness=b)
    unit = maps.unit_maps(lattice_of(world, params))
    i, j = np.triu_indices(len(unit))
    brute = np.abs(desired - unknown - b * (unit[i] + unit[j])).sum(-1).min()
    assert r.objective == pytest.approx(brute, rel=1e-9)
    assert dim == 1.0 or brute > np.sum(np.abs(desired - unknown))   # the dim case is dim
    assert np.all(r.configuration.brightness == b)
    refined = place_lights(world, desired, unknown, 2, maps, mode="improved",
                           rng=np.random.default_rng(0), fixed_brightness=b)
    assert refined.objective <= r.objective and np.all(refined.configuration.brightness == b)


@pytest.mark.parametrize("mode", ["improved", "nelder-mead"])
@pytest.mark.parametrize("b", [0.35, 1.0])
def test_fixed_brightness_is_returned_exactly_and_valid(mode, b):
    """Every light at b exactly (also when warm-started from dimmed lights), valid positions, and
    the reported objective is eq. (1) at b; Nelder-Mead ends no worse than its start."""
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    desired = np.ones(3) @ maps.unit_maps(np.array([[1.2, 1.2], [3.3, 1.0], [2.3, 3.2]]))
    start = LightConfiguration(np.array([[0.5, 0.5], [2.0, 2.0], [4.0, 3.0]]),
                               np.array([0.2, 0.0, 0.9]))
    start_objective = np.sum(np.abs(desired - b * maps.unit_maps(start.positions).sum(0)))
    params = PlacementParams(nm_max_evaluations=2000)
    for initial in (None, start):
        r = place_lights(world, desired, np.zeros_like(desired), 3, maps, mode=mode,
                         rng=np.random.default_rng(2), initial=initial, params=params,
                         fixed_brightness=b)
        assert np.all(r.configuration.brightness == b)
        assert_valid(world, r.configuration, params.margin)
        assert r.objective == pytest.approx(
            np.sum(np.abs(desired - b * maps.unit_maps(r.configuration.positions).sum(0))))
        if initial is not None:
            assert r.objective <= start_objective


def test_default_is_dimmable_and_unchanged():
    """``fixed_brightness=None`` is the default, bit for bit, and both placers still give the
    results recorded before fixed brightness existed (objective, evaluations, brightnesses)."""
    world = OBSTACLE_WORLD
    maps = FreeSpaceMaps(world)
    desired = np.ones(3) @ maps.unit_maps(np.array([[1.2, 1.2], [3.3, 1.0], [2.3, 3.2]]))
    params = PlacementParams(nm_max_evaluations=4000, nm_cold_starts=1)   # as recorded
    recorded = {"improved": (268166.73556618724, 14446,
                             [0.9152395794823045, 0.5544161164898089, 0.7950691602577669,
                              0.49320948603934345]),
                "nelder-mead": (506358.6613729861, 857,
                                [0.14643005893332683, 0.022273610075285055,
                                 0.6767281595285154, 0.8715860285255705])}
    for mode, (objective, evaluations, brightness) in recorded.items():
        a, b = (place_lights(world, desired, np.zeros_like(desired), 4, maps, mode=mode,
                             rng=np.random.default_rng(0), params=params, **extra)
                for extra in ({}, {"fixed_brightness": None}))
        np.testing.assert_array_equal(a.configuration.positions, b.configuration.positions)
        np.testing.assert_array_equal(a.configuration.brightness, b.configuration.brightness)
        assert a.objective == pytest.approx(objective, rel=1e-9)
        assert a.evaluations == evaluations
        np.testing.assert_allclose(a.configuration.brightness, brightness, rtol=1e-9)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan"), float("inf")])
def test_bad_fixed_brightness_raises(bad):
    world = World(nx=4, ny=4)
    desired = np.ones(world.free_cells.size)
    with pytest.raises(PlacementError, match=r"fixed_brightness must be in \(0, 1\]"):
        place_lights(world, desired, desired, 1, FreeSpaceMaps(world), mode="improved",
                     rng=np.random.default_rng(0), fixed_brightness=bad)


@pytest.mark.parametrize("fixed", [None, 0.6])
def test_best_candidate_is_the_argmin_of_every_direct_error(fixed):
    """The shortlisted L2 scoring picks the first minimiser of best_single_light's errors with
    its brightness and error, bit for bit: random maps, near-ties (a candidate and its copy
    scaled by 1 + 1e-15), exact ties (duplicates), dark candidates, and L1 as the plain path."""
    from lightplace_ros.core.decision.placement_problem import best_candidate
    rng = np.random.default_rng(2)
    world = World(nx=9, ny=9)
    provider = FreeSpaceMaps(world)
    for trial in range(200):
        maps = provider.unit_maps(rng.uniform(0, world.width, (int(rng.integers(1, 60)), 2)))
        if trial % 4 == 1:
            maps = np.vstack([maps, maps[:3] * (1 + 1e-15), maps[:2]])
        if trial % 5 == 2:
            maps[rng.integers(len(maps))] = 0.0
        unexplained = rng.uniform(-200, 900, maps.shape[1])
        if trial % 3 == 0:
            unexplained = rng.uniform(0.2, 1.0) * maps[rng.integers(len(maps))] + rng.normal(0, 1e-3, maps.shape[1])
        for norm in ("l2", "l1") if trial % 10 == 0 else ("l2",):
            brightness, errors = best_single_light(maps, unexplained, fixed, norm)
            k = int(np.argmin(errors))
            power = np.einsum("cx,cx->c", maps, maps) if trial % 2 else None
            assert best_candidate(maps, unexplained, fixed, norm, power) == (k, brightness[k], errors[k])


def test_gram_lattice_passes_place_as_the_direct_products(monkeypatch):
    """The large-problem lattice passes (running projections from the candidates' Gram matrix)
    place the lights where the direct per-light products do, to round-off."""
    from lightplace_ros.core.decision import placement_search
    world = World(nx=10, ny=10, obstacles=(Box(1.5, 1.8, 0.3, 0.4),))
    maps, desired = known_lights_case(world, 6, seed=4)
    desired = desired + np.random.default_rng(1).normal(0, 50, desired.size)
    unknown = np.zeros_like(desired)
    runs = []
    for limit in (placement_search.GRAM_MIN_ENTRIES, 0):
        monkeypatch.setattr(placement_search, "GRAM_MIN_ENTRIES", limit)
        runs.append(place_lights(world, desired, unknown, 8, maps, mode="improved",
                                 rng=np.random.default_rng(0), objective="l2"))
    direct, gram = runs
    assert direct.objective == pytest.approx(gram.objective, rel=1e-9)
    np.testing.assert_allclose(direct.configuration.positions, gram.configuration.positions, atol=1e-9)

"""Task levels (paper Table: A, B, C or a YAML file) and seeded scenarios.

A scenario is one environment of a level: obstacles, unknown lights, target lights (fixed by
the environment seed, or listed in the level file: core/light/level_layout.py) and the robot's start
cell (fixed by the run seed).

* Desired map: the target lights at full brightness in the same workspace *without* obstacles
  (paper V), evaluated at the free cells of the real world.
* Unknown map: the unknown lights through the simulated-truth model (5 reflections) in the
  world *with* obstacles. The paper does not condition L^u on obstacles (its footnote 1); we
  do, because physical background light is shadowed too, and the factor graph does not assume
  either way.
* Unknown brightness defaults to 0.1, not the paper's 0.5: with half brightness the unknown
  light alone is ~3x the desired light (see DESIGN.md), so no placement could match L^d.
  At 0.1 mean L^u / mean L^d is below 1 on every level (params/levels/README.md).
"""
from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from lightplace_ros.core.light.level_layout import (LISTS, LayoutError, check_is_list, check_lights_clear,
                                              explicit_layout)
from lightplace_ros.core.light.lighting import LightConfiguration, LightModel
from lightplace_ros.core.params import params_file, read_yaml
from lightplace_ros.core.light.world import Box, World

#: simulation defaults (paper V): sensor units at 1 m, clip radius (m; docs/concepts.md, Scenarios)
INTENSITY_CONSTANT = 100.0
CLIP_DISTANCE = 0.316
TRUTH_REFLECTIONS = 5
PREDICTION_REFLECTIONS = 1
#: what the placer minimises over free cells: "l1" = sum |L^d - L| (paper eq. 1), "l2" = the
#: sum of squares, i.e. the RMSE the studies score
PLACEMENT_OBJECTIVES = ("l1", "l2")

LEVEL_DIR = params_file("levels")
#: the overrides a study regime may make (params/regimes.yaml)
REGIME_FIELDS = ("unknown_brightness", "unknown_count_factor", "clip_distance",
                 "placement_objective")


class ScenarioError(ValueError):
    """A task level or level file that cannot be used (the message says why)."""


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and bool(np.isfinite(value))


def truth_model(world: World, clip_distance: float = CLIP_DISTANCE,
                cutoff: float | None = None) -> LightModel:
    """The simulated truth: 5 reflections (what the simulated sensor measures); ``cutoff``:
    the level's ``light_cutoff`` (None: exact)."""
    return LightModel(world, TRUTH_REFLECTIONS, INTENSITY_CONSTANT, clip_distance, cutoff=cutoff)


def prediction_model(world: World, clip_distance: float = CLIP_DISTANCE,
                     cutoff: float | None = None) -> LightModel:
    """The robot's analytical prediction: 1 reflection (``cutoff`` as in ``truth_model``)."""
    return LightModel(world, PREDICTION_REFLECTIONS, INTENSITY_CONSTANT, clip_distance,
                      cutoff=cutoff)


@dataclass(frozen=True)
class TaskLevel:
    """Counts and geometry of one task level. Lengths in metres.

    ``obstacles``, ``target_lights``, ``unknown_lights``: explicit lists (level_layout) that
    replace the seeded draw of that part; None = seeded. ``source``: the level file, for
    messages (not a level file field, not compared).
    """

    name: str
    n_obstacles: int
    n_unknown_lights: int
    n_target_lights: int
    n_configured_lights: int
    unknown_brightness: float = 0.1
    obstacle_side_range: tuple[float, float] = (0.35, 0.7)
    reflectivity: float = 0.35
    grid: tuple[int, int] = (13, 13)
    spacing: float = 0.35
    clip_distance: float = CLIP_DISTANCE
    placement_objective: str = "l2"
    light_cutoff: float | None = None
    obstacles: tuple | None = None
    target_lights: tuple | None = None
    unknown_lights: tuple | None = None
    source: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("obstacle_side_range", "grid"):
            value = getattr(self, name)
            if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(map(_is_number, value))):
                raise ScenarioError(f"level {self.name!r}: {name} must be a list of two numbers, got {value!r}")
        for name in ("unknown_brightness", "reflectivity", "spacing"):
            if not _is_number(getattr(self, name)):
                raise ScenarioError(f"level {self.name!r}: {name} must be a number, got {getattr(self, name)!r}")
        object.__setattr__(self, "obstacle_side_range", tuple(float(v) for v in self.obstacle_side_range))
        # a whole number written 13.0 is the integer 13 (the grid sizes arrays)
        object.__setattr__(self, "grid", tuple(int(n) if float(n).is_integer() else n
                                               for n in self.grid))
        for name in ("n_obstacles", "n_unknown_lights", "n_target_lights", "n_configured_lights"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ScenarioError(f"level {self.name!r}: {name} must be a non-negative integer, got {value!r}")
        if self.n_target_lights < 1 or self.n_configured_lights < 1:
            raise ScenarioError(f"level {self.name!r}: needs at least one target and one configured light")
        if not 0.0 <= self.unknown_brightness <= 1.0:
            raise ScenarioError(f"level {self.name!r}: unknown_brightness must be in [0, 1], "
                                f"got {self.unknown_brightness}")
        lo, hi = self.obstacle_side_range
        if not 0.0 < lo <= hi:
            raise ScenarioError(f"level {self.name!r}: obstacle_side_range must be 0 < min <= max, "
                                f"got {self.obstacle_side_range}")
        if not 0.0 <= self.reflectivity <= 1.0:
            raise ScenarioError(f"level {self.name!r}: reflectivity must be in [0, 1], got {self.reflectivity}")
        if len(self.grid) != 2 or any(int(n) != n or n < 2 for n in self.grid):
            raise ScenarioError(f"level {self.name!r}: grid must be two integers >= 2, got {self.grid}")
        cells = self.grid[0] * self.grid[1]
        for name in ("n_obstacles", "n_unknown_lights", "n_target_lights", "n_configured_lights"):
            if getattr(self, name) > cells:
                raise ScenarioError(f"level {self.name!r}: {name} {getattr(self, name)} is more than "
                                    f"the {cells} cells of the {self.grid[0]}x{self.grid[1]} grid")
        if not self.spacing > 0:
            raise ScenarioError(f"level {self.name!r}: spacing must be positive, got {self.spacing}")
        if not 0.0 < self.clip_distance < self.spacing:
            raise ScenarioError(f"level {self.name!r}: clip_distance must be in (0, spacing = "
                                f"{self.spacing}) m, got {self.clip_distance}")
        if self.light_cutoff is not None and not (_is_number(self.light_cutoff)
                                                  and self.light_cutoff > self.spacing):
            raise ScenarioError(f"level {self.name!r}: light_cutoff must be a number of metres "
                                f"above the spacing {self.spacing} (or left out: exact), got "
                                f"{self.light_cutoff!r}")
        if self.placement_objective not in PLACEMENT_OBJECTIVES:
            raise ScenarioError(f"level {self.name!r}: placement_objective must be one of "
                                f"{', '.join(PLACEMENT_OBJECTIVES)}, got {self.placement_objective!r}")
        if self.n_obstacles and self.obstacles is None and hi >= min(self.grid) * self.spacing:
            raise ScenarioError(f"level {self.name!r}: obstacles up to {hi} m do not fit the "
                                f"{min(self.grid) * self.spacing:g} m workspace")
        try:
            for name, value in explicit_layout(self).items():
                object.__setattr__(self, name, value)
        except LayoutError as exc:
            raise ScenarioError(f"level {self.name!r}: {exc}") from None


LEVELS: dict[str, TaskLevel] = {
    "A": TaskLevel("A", 8, 40, 7, 10),
    "B": TaskLevel("B", 12, 60, 9, 15),
    "C": TaskLevel("C", 16, 70, 12, 20),
}


#: the counts a level scales by area (``scaled_level``)
COUNT_FIELDS = ("n_obstacles", "n_unknown_lights", "n_target_lights", "n_configured_lights")


def scaled_level(base: TaskLevel | str, grid: tuple[int, int], name: str | None = None) -> TaskLevel:
    """``base`` on a ``grid`` = (nx, ny) of its cell spacing, with its densities per area kept:
    every count (``COUNT_FIELDS``) times the ratio of cells, rounded to the nearest integer
    (halves up); obstacle sizes, brightness, reflectivity, spacing, clip distance and objective
    stay: a larger room of the same clutter (params/levels/warehouse40.yaml is level A at
    40x40). ``name``: default ``"<base>-<nx>x<ny>"``. A level that lists its obstacles or
    lights cannot be scaled (a list has no density)."""
    base = load_level(base)
    listed = [n for n in LISTS if getattr(base, n) is not None]
    if listed:
        raise ScenarioError(f"level {base.name!r} lists {', '.join(listed)}: only seeded levels "
                            "can be scaled by area")
    nx, ny = (int(v) for v in grid)
    cells, base_cells = nx * ny, base.grid[0] * base.grid[1]
    counts = {f: (2 * getattr(base, f) * cells + base_cells) // (2 * base_cells) for f in COUNT_FIELDS}
    return dataclasses.replace(base, name=name or f"{base.name}-{nx}x{ny}", grid=(nx, ny),
                               source="", **counts)


def load_level(path_or_name: str | Path) -> TaskLevel:
    """A built-in level ("A", "B", "C"), a YAML file, or the name of a file in params/levels."""
    if isinstance(path_or_name, TaskLevel):
        return path_or_name
    if str(path_or_name) in LEVELS:
        return LEVELS[str(path_or_name)]
    path = Path(path_or_name)
    if not path.exists() and (LEVEL_DIR / f"{path_or_name}.yaml").is_file():
        path = LEVEL_DIR / f"{path_or_name}.yaml"
    if not path.exists():
        raise ScenarioError(f"no level named {path_or_name!r} (built-in: {', '.join(LEVELS)}) and no such file")
    try:
        data = read_yaml(path)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if not data:
        raise ScenarioError(f"{path}: the level file is empty")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: a level file must be a mapping of field: value")
    fields = {f.name for f in dataclasses.fields(TaskLevel)} - {"source"}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ScenarioError(f"{path}: unknown field(s) {unknown}; allowed: {sorted(fields)}")
    data.setdefault("name", path.stem)
    if not isinstance(data["name"], str) or not data["name"].strip():
        raise ScenarioError(f"{path}: name must be a text (the level's name in results and "
                            f"bags), got {data['name']!r}")
    data["source"] = str(path)
    for name, (count, _) in LISTS.items():
        if name in data:
            try:
                check_is_list(name, data[name])
            except LayoutError as exc:
                raise ScenarioError(f"{path}: {exc}") from None
            data.setdefault(count, len(data[name]))
    required = {f.name for f in dataclasses.fields(TaskLevel) if f.default is dataclasses.MISSING}
    missing = sorted(required - set(data))
    if missing:
        raise ScenarioError(f"{path}: missing field(s) {missing}")
    try:
        return TaskLevel(**data)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    except TypeError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc


@dataclass(frozen=True, eq=False)
class Scenario:
    """One environment of a level and a robot start. Maps are in free-cell order."""

    level: TaskLevel
    world: World
    unknown_lights: LightConfiguration
    target_lights: LightConfiguration
    desired: np.ndarray
    unknown: np.ndarray
    start_cell: int
    env_seed: int
    run_seed: int
    regime: str = "default"

    def truth_model(self) -> LightModel:
        """The simulated truth of this scenario's world, with the level's clip distance."""
        return truth_model(self.world, self.level.clip_distance, self.level.light_cutoff)

    def prediction_model(self) -> LightModel:
        """The robot's 1-reflection prediction, with the level's clip distance and cut-off."""
        return prediction_model(self.world, self.level.clip_distance, self.level.light_cutoff)


def regimes() -> dict[str, dict]:
    """The study regimes of ``params/regimes.yaml``: name -> overrides of the task level."""
    path = params_file("regimes.yaml")
    data = yaml.safe_load(path.read_text()) or {}
    for name, overrides in data.items():
        unknown = sorted(set(overrides or {}) - set(REGIME_FIELDS))
        if unknown:
            raise ScenarioError(f"{path}: regime {name!r} sets {unknown}; a regime may set "
                                f"{', '.join(REGIME_FIELDS)}")
    return {name: dict(overrides or {}) for name, overrides in data.items()}


def apply_regime(level: TaskLevel, regime: str) -> TaskLevel:
    """``level`` with the overrides of ``regime`` (``unknown_count_factor`` scales the number
    of seeded unknown lights; listed unknown lights keep their count and brightness)."""
    known = regimes()
    if regime not in known:
        raise ScenarioError(f"unknown regime {regime!r}; choose one of {', '.join(known)} "
                            "(params/regimes.yaml)")
    overrides = dict(known[regime])
    factor = float(overrides.pop("unknown_count_factor", 1.0))
    if factor != 1.0:
        if level.unknown_lights is not None:
            raise ScenarioError(f"regime {regime!r} scales the unknown-light count, but level "
                                f"{level.name!r} lists its unknown lights")
        overrides["n_unknown_lights"] = int(round(level.n_unknown_lights * factor))
    return dataclasses.replace(level, **overrides) if overrides else level


def _rng(tag: str, *seeds: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([*(int(s) for s in seeds), zlib.crc32(tag.encode())]))


def _free_positions(rng: np.random.Generator, world: World, n: int) -> np.ndarray:
    """n uniform positions in the workspace outside every obstacle (rejection sampling)."""
    x0, y0, x1, y1 = world.bounds
    out = np.zeros((0, 2))
    for _ in range(1000):
        if len(out) >= n:
            return out[:n]
        draw = rng.uniform((x0, y0), (x1, y1), size=(2 * n + 8, 2))
        out = np.concatenate([out, draw[world.sdf(draw) > 0.0]])
    raise ScenarioError("could not place lights outside the obstacles: the workspace is almost full")


def _largest_component(world: World) -> np.ndarray:
    """Free cells of the largest 4-connected component of the move graph."""
    label = np.full(world.n_cells, -1)
    best: list[int] = []
    for seed in world.free_cells:
        if label[seed] >= 0:
            continue
        label[seed] = seed
        stack, component = [int(seed)], []
        while stack:
            cell = stack.pop()
            component.append(cell)
            for other in world.move_graph[cell]:
                if label[other] < 0:
                    label[other] = seed
                    stack.append(other)
        if len(component) > len(best):
            best = component
    return np.sort(np.array(best, dtype=int))


def make_scenario(level: TaskLevel | str, env_seed: int, run_seed: int,
                  regime: str = "default") -> Scenario:
    """The scenario of ``level`` under ``regime`` for the seeds (same seeds, same scenario,
    bit for bit).

    A part the level lists explicitly replaces its seeded draw, but the draw is still made:
    the other parts then come out exactly as for the same level without the list. The target
    lights have a stream of their own, so a regime that changes the unknown lights leaves the
    obstacles, the desired map and the start cell as they are.
    """
    level = apply_regime(load_level(level), regime)
    where = f"{level.source + ': ' if level.source else ''}level {level.name!r}, env {env_seed}"
    rng = _rng("lightplace.scenario.environment", env_seed)
    nx, ny = level.grid
    bounds = World(nx=nx, ny=ny, spacing=level.spacing)
    obstacles = []
    for _ in range(level.n_obstacles):
        half = rng.uniform(*level.obstacle_side_range) / 2.0
        cx, cy = rng.uniform((half, half), (bounds.width - half, bounds.height - half))
        obstacles.append(Box(float(cx), float(cy), half, half, level.reflectivity))
    if level.obstacles is not None:
        obstacles = level.obstacles
    world = World(nx=nx, ny=ny, spacing=level.spacing, obstacles=tuple(obstacles))
    if world.free_cells.size == 0:
        raise ScenarioError(f"{where}: the obstacles cover every cell")
    unknown_lights = LightConfiguration(_free_positions(rng, world, level.n_unknown_lights),
                                        np.full(level.n_unknown_lights, level.unknown_brightness))
    target_rng = _rng("lightplace.scenario.targets", env_seed)
    target_lights = LightConfiguration(_free_positions(target_rng, world, level.n_target_lights),
                                       np.ones(level.n_target_lights))
    if level.unknown_lights is not None:
        listed = np.array(level.unknown_lights).reshape(-1, 3)
        unknown_lights = LightConfiguration(listed[:, :2], listed[:, 2])
    if level.target_lights is not None:
        target_lights = LightConfiguration(level.target_lights, np.ones(level.n_target_lights))
    if level.obstacles is None:
        try:
            for name in ("target_lights", "unknown_lights"):
                check_lights_clear(name, getattr(level, name) or (), world.obstacles, "seeded obstacle")
        except LayoutError as exc:
            raise ScenarioError(f"{where}: {exc}; list the measured obstacles too or use another "
                                "env_seed") from None
    points = world.cell_centres[world.free_cells]
    cutoff = level.light_cutoff
    desired = truth_model(bounds, level.clip_distance, cutoff).intensity(target_lights, points)
    unknown = truth_model(world, level.clip_distance, cutoff).intensity(unknown_lights, points)
    start_cell = int(_rng("lightplace.scenario.start", env_seed, run_seed).choice(_largest_component(world)))
    return Scenario(level, world, unknown_lights, target_lights, desired, unknown, start_cell,
                    int(env_seed), int(run_seed), regime)

"""Light placement (paper eq. 1, section IV-E): where the N lights go and how bright they are.

``place_lights`` minimises ``sum over free cells |L^d - (mean L^u + L^s(s))|`` with
``L^s(s) = brightness @ unit_maps(positions)``, lights inside the workspace and outside the
obstacles (keeping ``margin`` metres clearance), brightness in [0, 1], or fixed for lights that
cannot be dimmed (``fixed_brightness``: the field's lights; paper, Experiments: "the brightness of
light sources are fixed and the robot is able to control the positions of light sources only").
Two modes:
- ``"nelder-mead"``: the paper's optimiser, adaptive, with a budget that lets it converge;
- ``"improved"``: exact brightnesses (LP / weighted median) inside a local search over
  candidate positions with restarts (algorithm: ``placement_search``).
The initial placement of a mission (step 0) is the same call with ``unknown_mean = 0``.
The objective, constraints and exact sub-problems live in ``placement_problem``.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import yaml

from lightplace_ros.core.belief.factor_graph import single_threaded_blas
from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.params import params_file
from lightplace_ros.core.decision.placement_problem import PlacementError, PlacementProblem, UnitMapProvider
from lightplace_ros.core.decision.placement_search import ImprovedSearch, nelder_mead
from lightplace_ros.core.light.world import World

__all__ = ["MODES", "PlacementError", "PlacementParams", "PlacementResult", "UnitMapProvider",
           "load_placement_params", "place_lights"]

MODES = ("nelder-mead", "improved")

@dataclass(frozen=True)
class PlacementParams:
    """Tuning of both placers. Meaning and units: ``params/placement.yaml`` (same defaults)."""

    margin: float = 0.05
    nm_max_evaluations: int = 40000
    nm_xatol: float = 1e-2
    nm_fatol_relative: float = 1e-3
    nm_initial_step: float = 0.6
    nm_obstacle_penalty: float = 1.0
    nm_cold_starts: int = 4
    candidate_spacing: float = 0.35
    restarts: int = 3
    kick_fraction: float = 0.25
    max_sweeps: int = 14
    refine_steps: tuple[float, ...] = (0.175, 0.0875, 0.04375, 0.02, 0.01)
    min_improvement: float = 1e-5
    large_candidate_spacing: float = 0.7
    large_refine_steps: tuple[float, ...] = (0.175, 0.0875)
    nm_large_evaluations_per_light: int = 40

    def __post_init__(self) -> None:
        object.__setattr__(self, "refine_steps", tuple(float(s) for s in self.refine_steps))
        object.__setattr__(self, "large_refine_steps",
                           tuple(float(s) for s in self.large_refine_steps))
        positive = ("margin", "nm_max_evaluations", "nm_xatol", "nm_fatol_relative",
                    "nm_initial_step", "candidate_spacing", "max_sweeps",
                    "large_candidate_spacing", "nm_large_evaluations_per_light")
        for name in positive:
            if not getattr(self, name) > 0:
                raise PlacementError(f"placement parameter {name} must be > 0, got "
                                     f"{getattr(self, name)}")
        if int(self.nm_cold_starts) != self.nm_cold_starts or self.nm_cold_starts < 1:
            raise PlacementError(f"nm_cold_starts must be an integer >= 1, got {self.nm_cold_starts}")
        if self.nm_obstacle_penalty < 0 or self.restarts < 0 or self.min_improvement < 0:
            raise PlacementError("nm_obstacle_penalty, restarts and min_improvement must be >= 0")
        if not 0.0 < self.kick_fraction <= 1.0:
            raise PlacementError(f"kick_fraction must be in (0, 1], got {self.kick_fraction}")
        for name in ("refine_steps", "large_refine_steps"):
            if any(s <= 0 for s in getattr(self, name)):
                raise PlacementError(f"{name} must be positive, got {getattr(self, name)}")


def load_placement_params(path: str | Path | None = None) -> PlacementParams:
    """Read a placement YAML (default ``params/placement.yaml``); unknown keys are an error."""
    path = Path(path) if path is not None else params_file("placement.yaml")
    data = yaml.safe_load(path.read_text()) or {}
    known = {f.name for f in fields(PlacementParams)}
    unknown = set(data) - known
    if unknown:
        raise PlacementError(f"{path}: unknown placement parameters {sorted(unknown)}; "
                             f"known: {sorted(known)}")
    return PlacementParams(**data)


@dataclass(frozen=True)
class PlacementResult:
    configuration: LightConfiguration   # always valid for the world
    objective: float                    # eq. (1) at the configuration, via the unit-map provider
    evaluations: int                    # objective evaluations (improved: candidate scores + LPs)
    seconds: float                      # wall time of the call
    converged: bool                     # NM: tolerances met; improved: lattice sweeps settled


def place_lights(world: World, desired: np.ndarray, unknown_mean: np.ndarray, n_lights: int,
                 unit_maps: UnitMapProvider, *, mode: str, rng: np.random.Generator,
                 initial: LightConfiguration | None = None,
                 params: PlacementParams | None = None,
                 fixed_brightness: float | None = None,
                 objective: str = "l1") -> PlacementResult:
    """Optimise a configuration of ``n_lights`` lights for eq. (1).

    ``desired`` and ``unknown_mean`` are maps in free-cell order. ``initial`` (the active
    configuration, if any) is the Nelder-Mead start (a warm start) and one of the improved
    search's starts; without it Nelder-Mead runs from ``nm_cold_starts`` random valid
    configurations drawn from ``rng`` and keeps the best (one cold start is a trap: the
    configuration of step 0 stays for the whole mission under First Step).
    ``objective``: "l1" (paper eq. 1) or "l2" (sum of squares, the RMSE the studies score).
    ``fixed_brightness`` b in (0, 1] is for lights that cannot be dimmed: only positions are
    optimised and every returned light has brightness b exactly (``initial``'s brightnesses
    are ignored). All ``n_lights`` are placed, none is left off: the paper's robot "always
    configures all available light sources", and an operator told to place N lights at b
    places N. It is an argument, not a ``PlacementParams`` field, because it describes the
    lights (like ``n_lights``), not the tuning of the optimisers. ``None``: dimmable lights.
    """
    start = time.perf_counter()
    params = params or PlacementParams()
    if mode not in MODES:
        raise PlacementError(f"unknown placement mode {mode!r}; choose one of {MODES}")
    if int(n_lights) != n_lights or n_lights < 1:
        raise PlacementError(f"n_lights must be a positive integer, got {n_lights}")
    n_lights = int(n_lights)
    desired = np.asarray(desired, dtype=float)
    unknown_mean = np.asarray(unknown_mean, dtype=float)
    n_free = world.free_cells.size
    for name, m in (("desired", desired), ("unknown_mean", unknown_mean)):
        if m.shape != (n_free,) or not np.all(np.isfinite(m)):
            raise PlacementError(f"{name} must be {n_free} finite values (free-cell order), "
                                 f"got shape {m.shape}")
    if initial is not None and len(initial.brightness) != n_lights:
        raise PlacementError(f"initial configuration has {len(initial.brightness)} lights, "
                             f"expected {n_lights}")
    # a cut-off light model (a large map: core/light/local_maps.py) computes each map on
    # demand: Nelder-Mead reads blended lattice maps there and has a budget per light, the
    # improved search a coarser candidate lattice and fewer refinement steps
    large = getattr(unit_maps, "cutoff", None) is not None
    maps = unit_maps.lattice() if large and mode == "nelder-mead" else unit_maps
    problem = PlacementProblem(world, desired - unknown_mean, maps, params.margin,
                               fixed_brightness, objective)

    if mode == "nelder-mead":
        if initial is not None:
            starts = [(problem.project(initial.positions), initial.brightness)]
        else:
            starts = [(problem.random_positions(n_lights, rng), rng.uniform(size=n_lights))
                      for _ in range(params.nm_cold_starts)]
        # on a large map the budget is per light and per placement, shared by the cold starts
        budget = (max(1, min(params.nm_max_evaluations,
                             params.nm_large_evaluations_per_light * n_lights) // len(starts))
                  if large else params.nm_max_evaluations)
        runs = [nelder_mead(problem, positions, np.asarray(brightness, float),
                            max_evaluations=budget, xatol=params.nm_xatol,
                            fatol_relative=params.nm_fatol_relative,
                            initial_step=params.nm_initial_step,
                            obstacle_penalty=params.nm_obstacle_penalty)
                for positions, brightness in starts]
        scores = [problem.objective(run.positions, np.clip(run.brightness, 0.0, 1.0)) for run in runs]
        outcome = runs[int(np.argmin(scores))]
        outcome.evaluations = sum(run.evaluations for run in runs)
    else:
        search = ImprovedSearch(problem, candidate_spacing=(params.large_candidate_spacing if large
                                                            else params.candidate_spacing),
                                restarts=params.restarts, kick_fraction=params.kick_fraction,
                                max_sweeps=params.max_sweeps,
                                refine_steps=params.large_refine_steps if large else params.refine_steps,
                                min_improvement=params.min_improvement)
        with single_threaded_blas() if large else contextlib.nullcontext():
            outcome = search.run(n_lights, rng,
                                 None if initial is None else np.asarray(initial.positions, float),
                                 None if initial is None else np.asarray(initial.brightness, float))

    configuration = LightConfiguration(np.array(outcome.positions, dtype=float),
                                       np.clip(outcome.brightness, 0.0, 1.0))
    configuration.validate(world)
    return PlacementResult(configuration, problem.objective(configuration.positions,
                                                            configuration.brightness),
                           outcome.evaluations, time.perf_counter() - start, outcome.converged)

"""The in-process mission loop: the oracle the ROS node graph must reproduce exactly.

A mission is: initial placement (analytical model only) and a first plan at step 0, then for
each step 1..T: move (per plan) -> sense -> belief update -> trigger (maybe place) -> plan.

The loop is assembled from the same four components the nodes wrap, so the graph and this loop
run the same code on the same inputs with the same per-component random streams:
``SimulatedEnvironment`` (sim node), the belief (belief node), ``Reconfigurer`` (trigger/placer
node) and ``Navigator`` (planner node).
"""
from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from lightplace_ros.core.belief.factor_graph import FactorGraphBelief
from lightplace_ros.core.belief.params import load_belief_params
from lightplace_ros.core.belief.residual_gp import ResidualGPBelief
from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.params import params_file
from lightplace_ros.core.decision.planner import make_planner, reachable_positions
from lightplace_ros.core.decision.planner_base import BeliefSnapshot, Plan, PlannerParams
from lightplace_ros.core.decision.placement import load_placement_params, place_lights
from lightplace_ros.core.light.scenario import Scenario, make_scenario
from lightplace_ros.core.settings import MissionError, MissionSettings  # noqa: F401 (re-exported)
from lightplace_ros.core.light.local_maps import CutoffMaps
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.decision.trigger import ReconfigurationBudget, make_trigger
from lightplace_ros.core.decision.trigger_statistic import BeliefMaps, DesiredMapLikelihood
from lightplace_ros.core.light.simulated_environment import (  # noqa: F401 (re-exported)
    SimulatedEnvironment, configuration_dict, configuration_from_dict, rmse)


class Reconfigurer:
    """Trigger + placer: decides when to re-place the lights and where they go."""

    def __init__(self, scenario: Scenario, settings: MissionSettings, basis: TransportBasis,
                 rng: np.random.Generator):
        self.scenario = scenario
        self.settings = settings
        self._basis = basis
        self._rng = rng
        self._params = load_placement_params()
        # on a cut-off level the placer's model, whose cache holds the placed lights' maps
        # (the same values as a fresh model's: a map does not depend on the cache)
        self._prediction = (basis.model if isinstance(basis, CutoffMaps)
                            else scenario.prediction_model())
        self._points = scenario.world.cell_centres[scenario.world.free_cells]
        self.trigger = build_trigger(settings)
        self.likelihood = DesiredMapLikelihood(scenario.desired, settings.trigger_statistic)
        self.configuration: LightConfiguration | None = None
        self.config_id = 0
        self.last_objective = float("nan")
        self.last_evaluations = 0

    def place(self, unknown_mean: np.ndarray) -> LightConfiguration:
        """Optimise a new configuration given the current estimate of the unknown light."""
        result = place_lights(self.scenario.world, self.scenario.desired, unknown_mean,
                              self.scenario.level.n_configured_lights, self._basis,
                              mode=self.settings.placer, rng=self._rng,
                              initial=self.configuration, params=self._params,
                              fixed_brightness=self.settings.fixed_brightness or None,
                              objective=self.scenario.level.placement_objective)
        self.configuration = result.configuration
        self.last_objective = float(result.objective)
        self.last_evaluations = int(result.evaluations)
        return self.configuration

    def predicted_configured(self) -> np.ndarray:
        """The 1-reflection prediction of L^s for the active configuration (free-cell order)."""
        return self._prediction.intensity(self.configuration, self._points)

    def statistic(self, maps: BeliefMaps) -> float:
        """The trigger's statistic (log L of the desired map) of a belief of this configuration."""
        return self.likelihood(maps)

    def decide(self, step: int, statistic: float) -> bool:
        """True when the trigger fires at this step (the caller then calls ``place``)."""
        return self.trigger.should_reconfigure(step, statistic)

    def placed(self, step: int, maps: BeliefMaps) -> float:
        """A new configuration is active with belief ``maps``: restart the trigger's history
        and return the statistic under the new configuration.

        The history restarts empty, not from this value: the belief of a configuration before
        any measurement under it is a prediction whose variance the previous-configuration
        factors inflate, so its log L sits above what the first measurement gives and, as the
        history's max, made that measurement look like a drop (back-to-back re-configurations
        in a pilot). Logprob's max therefore runs over beliefs with evidence of the active
        configuration (docs/concepts.md, Trigger).
        """
        statistic = self.likelihood.placed(maps)
        self.trigger.reset(step)
        return statistic

    def reconfigurations_left(self) -> int | None:
        """Re-placements the budget still allows after the active configuration (each one after
        the initial placement raised ``config_id`` by one); None when unlimited."""
        limit = self.settings.max_reconfigurations
        return max(0, limit - self.config_id) if limit else None

    def state(self) -> dict:
        """What the next decisions depend on, as plain JSON data: the trigger's history and its
        statistic's, the random stream's position and the active configuration (the placer node
        checkpoints it)."""
        return {"trigger": self.trigger.state(), "statistic": self.likelihood.state(),
                "rng": self._rng.bit_generator.state,
                "configuration": (None if self.configuration is None
                                  else configuration_dict(self.configuration)),
                "config_id": self.config_id, "last_objective": self.last_objective,
                "last_evaluations": self.last_evaluations}

    def restore(self, state: dict) -> None:
        """Continue from a ``state()``: the same decisions follow, bit for bit."""
        self.trigger.restore(state["trigger"])
        self.likelihood.restore(state["statistic"])
        self._rng.bit_generator.state = state["rng"]
        saved = state["configuration"]
        self.configuration = None if saved is None else configuration_from_dict(saved)
        self.config_id = int(state["config_id"])
        self.last_objective = float(state["last_objective"])
        self.last_evaluations = int(state["last_evaluations"])


def build_trigger(settings: MissionSettings) -> ReconfigurationBudget:
    """The trigger a mission's settings name, with its parameter, held to the settings'
    re-placement budget (which lets every firing through when both limits are 0)."""
    return ReconfigurationBudget(named_trigger(settings), settings.max_reconfigurations,
                                 settings.min_steps_between_reconfigurations)


def named_trigger(settings: MissionSettings):
    """The trigger a mission's settings name, with its parameter."""
    if settings.trigger == "logprob":
        return make_trigger("logprob", alpha=float(settings.trigger_param))
    if settings.trigger == "every":
        return make_trigger("every_n", n=int(settings.trigger_param))
    if settings.trigger == "first":
        return make_trigger("first_step")
    return make_trigger("last_step", total_steps=settings.steps)


@dataclass(frozen=True)
class ProposedPlan:
    """A plan computed without committing to it (``Navigator.propose``): the plan and where
    it leaves the planner's random stream. ``Navigator.adopt`` makes it the navigator's, as
    long as nothing changed the navigator since (``version``)."""

    plan: Plan
    rng_state: dict
    version: int


class Navigator:
    """The planner plus the queue of planned cells still to execute, and the cells found
    blocked in the field (``block``), which no plan moves into again."""

    def __init__(self, scenario: Scenario, settings: MissionSettings, rng: np.random.Generator):
        params = planner_params(settings)
        self.depth = params.depth
        self._make_planner = lambda blocked: make_planner(settings.planner, scenario.world,
                                                          params, blocked)
        self._planner = self._make_planner(())
        self._rng = rng
        self.queue: list[int] = []
        self.blocked: set[int] = set()
        self.last_plan: Plan | None = None
        self._version = 0     # counts the changes of queue, random stream and blocked cells

    def block(self, cell: int) -> None:
        """Never plan a move into ``cell`` again (the robot could not reach it); the queue,
        which may lead through it, is dropped: the next ``update`` plans again."""
        self.blocked.add(int(cell))
        self._planner = self._make_planner(self.blocked)
        self.queue = []
        self._version += 1

    def update(self, cell: int, snapshot: BeliefSnapshot, replan: bool) -> None:
        """Plan again from ``cell`` when the queue is empty or the belief changed configuration."""
        if replan or not self.queue:
            self.adopt(self.propose(cell, snapshot))

    def propose(self, cell: int, snapshot: BeliefSnapshot) -> ProposedPlan:
        """The plan ``update`` would make from ``cell`` on ``snapshot``, leaving the navigator
        as it is: the planner node plans on a belief before the step report says whether
        the lights stay, and keeps the plan only if they do."""
        before = self._rng.bit_generator.state
        try:
            plan = self._planner.plan(cell, snapshot, self._rng)
            return ProposedPlan(plan, self._rng.bit_generator.state, self._version)
        finally:
            self._rng.bit_generator.state = before

    def is_current(self, proposed: ProposedPlan) -> bool:
        """Whether ``proposed`` was made from this navigator as it is now."""
        return proposed.version == self._version

    def adopt(self, proposed: ProposedPlan) -> None:
        """Make a proposed plan the navigator's: the state ``update`` leaves after planning."""
        if not self.is_current(proposed):
            raise ValueError("the plan was proposed to an earlier state of this navigator")
        self.last_plan = proposed.plan
        self.queue = list(proposed.plan.cells)
        self._rng.bit_generator.state = proposed.rng_state
        self._version += 1

    def next_cell(self) -> int:
        self._version += 1
        return self.queue.pop(0)

    def state(self) -> dict:
        """What the next decisions depend on, as plain JSON data: the queue, the random
        stream's position and the blocked cells (the planners keep nothing else between
        plans)."""
        return {"queue": [int(c) for c in self.queue], "rng": self._rng.bit_generator.state,
                "blocked": sorted(self.blocked)}

    def restore(self, state: dict) -> None:
        """Continue from a ``state()``: the same decisions follow, bit for bit."""
        self.queue = [int(c) for c in state["queue"]]
        self._rng.bit_generator.state = state["rng"]
        self.blocked = {int(c) for c in state["blocked"]}
        self._planner = self._make_planner(self.blocked)
        self._version += 1


def planner_params(settings: MissionSettings) -> PlannerParams:
    """params/planner.yaml with the settings' planning depth, if they set one."""
    params = PlannerParams.from_yaml(params_file("planner.yaml"))
    return replace(params, depth=int(settings.planner_depth)) if settings.planner_depth else params


def make_belief(model: str, world):
    """The belief for a model name ("factor-graph" or "gp") with its params from params/."""
    graph_params, gp_params = load_belief_params(params_file("belief.yaml"))
    if model == "factor-graph":
        return FactorGraphBelief(world, graph_params)
    return ResidualGPBelief(world, gp_params)


#: above this many free cells a planner snapshot carries the covariance among the reachable
#: cells only (``covariance_block``), not their whole rows: the search reads no other column,
#: and its plans stay those of the whole rows up to here bit for bit (the 13x13 to 40x40
#: levels' results; the search's sums over fewer columns may round differently)
BLOCK_SNAPSHOT_ABOVE = 2000


def snapshot_of(belief, cell: int, depth: int) -> BeliefSnapshot:
    """What a planner of ``depth`` moves at ``cell`` needs from a belief: the mean of L, its
    variance, the covariance rows of the cells it can reach (on a map of more than
    ``BLOCK_SNAPSHOT_ABOVE`` free cells, only at those cells' columns), and the sensor noise."""
    rows = reachable_positions(belief.world, cell, depth)
    covariance = (belief.covariance_block(rows) if belief.n > BLOCK_SNAPSHOT_ABOVE
                  else belief.covariance_rows(rows))
    return BeliefSnapshot(mean=belief.mean(), covariance=covariance,
                          measurement_variance=belief.measurement_variance, rows=rows,
                          variance=belief.covariance_diagonal())


_BASIS_CACHE: dict = {}


def transport_basis(scenario: Scenario) -> TransportBasis | CutoffMaps:
    """The transport basis of a scenario's 1-reflection model, built once per world and clip
    distance per process; on a level with ``light_cutoff`` the on-demand cut-off maps instead
    (core/light/local_maps.py)."""
    world = scenario.world
    key = (world, scenario.level.clip_distance, scenario.level.light_cutoff)
    if key not in _BASIS_CACHE:
        points = world.cell_centres[world.free_cells]
        _BASIS_CACHE[key] = (TransportBasis.build(scenario.prediction_model(), points)
                             if scenario.level.light_cutoff is None
                             else CutoffMaps(scenario.prediction_model(), points))
    return _BASIS_CACHE[key]


@dataclass
class MissionResult:
    settings: dict
    final_rmse: float
    rmse_per_step: list[float]
    placement_steps: list[int]
    path: list[int]
    log_likelihood_per_step: list[float]
    placement_objectives: list[float]
    final_configuration: dict
    wall_seconds: float
    component_seconds: dict = field(default_factory=dict)
    #: compute of each step 1..T by component: belief update, trigger, any placement (with the
    #: simulated truth and the belief's re-configuration), planner snapshot, plan
    step_seconds: list[dict] = field(default_factory=list)

    def to_json_dict(self, timings: bool = True) -> dict:
        d = asdict(self)
        if not timings:
            for key in ("wall_seconds", "component_seconds", "step_seconds"):
                d.pop(key)
        return d


def run_mission(settings: MissionSettings, progress=None) -> MissionResult:
    """Run one mission in-process. ``progress(step)`` is called after each step if given."""
    settings.validate()
    start = time.perf_counter()
    seconds: dict[str, float] = defaultdict(float)

    def timed(component, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        seconds[component] += time.perf_counter() - t0
        return out

    scenario = timed("scenario", make_scenario, settings.level, settings.env_seed, settings.seed,
                     settings.regime)
    world = scenario.world
    basis = timed("transport basis", transport_basis, scenario)
    env = SimulatedEnvironment(scenario, settings.sensor_noise_std, settings.rng("sensor"))
    belief = make_belief(settings.model, world)
    reconfigurer = Reconfigurer(scenario, settings, basis, settings.rng("placer"))
    navigator = Navigator(scenario, settings, settings.rng("planner"))

    def configure(step, unknown_mean):
        configuration = timed("placement", reconfigurer.place, unknown_mean)
        timed("simulated truth", env.apply_configuration, configuration)
        timed("simulated truth", lambda: env.true_total)
        timed("belief", belief.set_configuration, reconfigurer.config_id,
              timed("prediction", reconfigurer.predicted_configured))
        reconfigurer.placed(step, timed("belief", BeliefMaps.of, belief))

    configure(0, np.zeros(world.free_cells.size))
    placement_steps = [0]
    objectives = [reconfigurer.last_objective]
    def plan(cell, replan):
        snapshot = timed("snapshot", snapshot_of, belief, cell, navigator.depth)
        timed("planning", navigator.update, cell, snapshot, replan)

    cell = scenario.start_cell
    plan(cell, True)
    path, rmses, lls, step_seconds = [cell], [], [], []
    for step in range(1, settings.steps + 1):
        cell = navigator.next_cell()
        value = env.measure(cell)
        before = dict(seconds)
        timed("belief", belief.add_measurement, cell, value)
        ll = timed("trigger", reconfigurer.statistic, timed("belief", BeliefMaps.of, belief))
        reconfigured = timed("trigger", reconfigurer.decide, step, ll)
        if reconfigured:
            reconfigurer.config_id += 1
            configure(step, belief.mean_unknown())
            placement_steps.append(step)
            objectives.append(reconfigurer.last_objective)
        path.append(cell)
        rmses.append(env.rmse())
        lls.append(ll)
        if step < settings.steps:
            plan(cell, reconfigured)
        step_seconds.append({k: v - before.get(k, 0.0) for k, v in seconds.items()
                             if v != before.get(k, 0.0)})
        if progress is not None:
            progress(step)
    return MissionResult(settings=asdict(settings), final_rmse=rmses[-1], rmse_per_step=rmses,
                         placement_steps=placement_steps, path=path, log_likelihood_per_step=lls,
                         placement_objectives=objectives,
                         final_configuration=configuration_dict(reconfigurer.configuration),
                         wall_seconds=time.perf_counter() - start,
                         component_seconds=dict(seconds), step_seconds=step_seconds)

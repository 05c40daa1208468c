"""How good a mission's light is, against reference points of its scenario.

Final RMSE alone cannot tell systems apart when every system ends close to what any placement
can reach, so a result is read against three reference points of the scenario (free cells,
true 5-reflection light, true unknown light L^u):

- ``all_off``: RMSE with every controllable light off, ``RMS(L^d - L^u)``;
- ``floor``: ``RMS(max(L^u - L^d, 0))``, error no placement can remove (lights only add light);
- ``oracle``: the best placement we can find knowing the truth: the improved placer with the
  true L^u, minimising the sum of squares, from ``ORACLE_STARTS`` independent random streams
  and then ``ORACLE_POLISH_ROUNDS`` rounds warm-started from the best layout so far (a
  mission's successive warm-started placements otherwise beat a cold search), on each of two
  light models (a transport basis of the truth model, and the robot's
  1-reflection basis, whose smoother landscape sometimes leads the local search to a better
  layout: level A env 2 by 0.04 %), each brightness vector then re-fitted exactly on the truth
  model's own unit maps; the lowest true RMSE wins. An upper bound on the true optimum.

and per-run metrics: RMSE at fixed steps and averaged over steps (the anytime view), gap closed
``(all_off - x) / (all_off - oracle)`` and regret ``(x - oracle) / oracle``. A metric whose
denominator is zero (a level where no placement helps: oracle = all off; an oracle of RMSE 0)
is undefined: ``None``, and ``run_metrics`` says why under ``undefined``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from lightplace_ros.core.decision.placement import place_lights
from lightplace_ros.core.decision.placement_problem import optimal_brightness
from lightplace_ros.core.evaluation_cache import cached
from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.light.scenario import Scenario
from lightplace_ros.core.light.transport import TransportBasis
from lightplace_ros.core.seeding import component_rng

#: the oracle searches up to this many free cells (a 25x25 level): beyond, its 14 placements on a
#: 5-reflection basis of the whole workspace cost minutes to hours, so a larger map reports
#: ``oracle = None`` (and no gap closed / regret) instead of keeping a user waiting
ORACLE_MAX_FREE_CELLS = 625
ORACLE_STARTS = 8
#: then warm-started rounds from the best layout so far (as a mission's successive placements)
ORACLE_POLISH_ROUNDS = 6
#: the steps whose RMSE a run reports beside the final one
CHECKPOINT_STEPS = (10, 20, 30, 50)


@dataclass(frozen=True)
class ReferencePoints:
    """RMSE reference points of one scenario (see the module docstring)."""

    all_off: float
    floor: float
    oracle: float | None           # None above ORACLE_MAX_FREE_CELLS
    unknown_above_desired: float   # fraction of free cells where L^u alone exceeds L^d

    def to_dict(self) -> dict:
        return asdict(self)


def reference_points(scenario: Scenario, prediction_basis: TransportBasis) -> ReferencePoints:
    """The reference points of a scenario (seconds: builds a truth-model basis and runs the
    oracle search, up to ``ORACLE_MAX_FREE_CELLS``); ``prediction_basis``: the scenario's
    1-reflection basis (``core.mission.transport_basis``)."""
    desired, unknown = scenario.desired, scenario.unknown
    target = desired - unknown
    oracle = (oracle_rmse(scenario, prediction_basis)
              if scenario.world.free_cells.size <= ORACLE_MAX_FREE_CELLS else None)
    return ReferencePoints(all_off=rms(target), floor=rms(np.maximum(unknown - desired, 0.0)),
                           oracle=oracle, unknown_above_desired=float(np.mean(unknown > desired)))


def scenario_reference_points(scenario: Scenario) -> ReferencePoints:
    """``reference_points`` on the scenario's own 1-reflection basis, computed once per
    scenario and code (``core/evaluation_cache.py``)."""
    from lightplace_ros.core.mission import transport_basis
    return cached("reference_points", scenario,
                  lambda: reference_points(scenario, transport_basis(scenario)),
                  lambda stored: ReferencePoints(**stored))


def oracle_rmse(scenario: Scenario, prediction_basis: TransportBasis) -> float:
    """The true RMSE of the oracle's placement (module docstring)."""
    desired, unknown = scenario.desired, scenario.unknown
    target = desired - unknown
    points = scenario.world.cell_centres[scenario.world.free_cells]
    truth = scenario.truth_model()
    bases = {"truth": TransportBasis.build(truth, points), "prediction": prediction_basis}
    best = np.inf
    for name, basis in bases.items():
        best_here, layout = np.inf, None
        for run in range(ORACLE_STARTS + ORACLE_POLISH_ROUNDS):
            warm = layout if run >= ORACLE_STARTS else None
            placed = place_lights(scenario.world, desired, unknown,
                                  scenario.level.n_configured_lights, basis, mode="improved",
                                  objective="l2", initial=warm,
                                  rng=component_rng(f"oracle.{name}.{run}", scenario.env_seed, 0))
            maps = truth.unit_maps(placed.configuration.positions, points)
            brightness, _ = optimal_brightness(maps, target, "l2")
            score = rms(target - brightness @ maps)
            if score < best_here:
                best_here = score
                layout = LightConfiguration(placed.configuration.positions, brightness)
        best = min(best, best_here)
    return float(best)


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


#: a denominator at most this share of all_off counts as zero (the metric is undefined)
ZERO_DENOMINATOR = 1e-9


def why_undefined(refs: ReferencePoints) -> dict[str, str]:
    """The metrics that ``refs`` leave undefined, each with the reason (empty when none)."""
    if refs.oracle is None:
        return {}
    tiny = ZERO_DENOMINATOR * max(refs.all_off, 1.0)
    reasons = {}
    if refs.all_off - refs.oracle <= tiny:
        reasons["gap_closed"] = ("no placement does better than all lights off (oracle = all "
                                 "off): there is no gap to close")
    if refs.oracle <= tiny:
        reasons["regret"] = "the oracle's RMSE is 0: a relative excess over it is undefined"
    return reasons


def gap_closed(rmse: float, refs: ReferencePoints) -> float | None:
    """Share of the reducible gap (all off -> oracle) a result closes; 1 = as good as the
    oracle; None when there is no gap (``why_undefined``)."""
    if "gap_closed" in why_undefined(refs):
        return None
    return float((refs.all_off - rmse) / (refs.all_off - refs.oracle))


def regret(rmse: float, refs: ReferencePoints) -> float | None:
    """Relative excess RMSE over the oracle; 0 = as good as the oracle; None for an oracle
    of RMSE 0."""
    if "regret" in why_undefined(refs):
        return None
    return float((rmse - refs.oracle) / refs.oracle)


def run_metrics(rmse_per_step: list[float], placement_steps: list[int],
                refs: ReferencePoints | None = None) -> dict:
    """The per-run metrics of a mission (steps 1..T; ``placement_steps`` includes step 0)."""
    rmses = np.asarray(rmse_per_step, dtype=float)
    mean = float(rmses.mean())
    metrics = {f"rmse_step_{s}": float(rmses[s - 1]) for s in CHECKPOINT_STEPS if s <= rmses.size}
    metrics.update(final_rmse=float(rmses[-1]), mean_rmse=mean,
                   reconfigurations=len(placement_steps) - 1,
                   reconfiguration_steps=[int(s) for s in placement_steps[1:]])
    if refs is not None and refs.oracle is not None:
        metrics.update(gap_closed=gap_closed(rmses[-1], refs), regret=regret(rmses[-1], refs),
                       mean_gap_closed=gap_closed(mean, refs), mean_regret=regret(mean, refs))
        undefined = why_undefined(refs)
        if undefined:
            metrics["undefined"] = {f"{prefix}{name}": reason for name, reason in undefined.items()
                                    for prefix in ("", "mean_")}
    return metrics


def with_evaluation(result: dict) -> dict:
    """``result`` (a ``MissionResult.to_json_dict()`` object) with the reference points of its
    scenario (all lights off, hard floor, oracle) and the per-run metrics against them: the
    result document of ``lightplace mission --json`` and of the graph's mission monitor."""
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.core.mission import MissionSettings
    settings = MissionSettings(**result["settings"])
    scenario = make_scenario(settings.level, settings.env_seed, settings.seed, settings.regime)
    refs = scenario_reference_points(scenario)
    return {**result, "references": refs.to_dict(),
            "metrics": run_metrics(result["rmse_per_step"], result["placement_steps"], refs)}

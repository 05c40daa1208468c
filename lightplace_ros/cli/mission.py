"""``lightplace mission``: one simulated mission in-process, printed as JSON or a summary.

Prints on stdout the summary (final and mean RMSE, the reference points with the gap closed
and regret, the re-configurations and their steps, the compute per step and per component) or
with ``--json`` one JSON object: the result, its ``references`` and ``metrics`` (a metric
undefined for the run is ``null`` with its reason under ``metrics.undefined``). A progress bar
goes to stderr on a terminal. Writes no file. Exits 0 with the result, 2 for a bad flag or
level, or a grid too large for the memory (checked before the mission starts).
"""
from __future__ import annotations

import argparse
import json

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import UsageError
from lightplace_ros.cli.console import abbreviated, progress_bar
from lightplace_ros.core.settings import (DEFAULT_SYSTEM, MODELS, PLACERS, PLANNERS, STATISTICS,
                                          SYSTEMS, TRIGGERS, MissionSettings)

#: triggers whose behaviour a --trigger-param sets
PARAMETRISED_TRIGGERS = ("logprob", "every")


def add_seed_arguments(parser: argparse.ArgumentParser) -> None:
    """``--level``, ``--env-seed`` and ``--seed``: what every command that builds a scenario
    takes, with the same defaults, so ``lightplace scenario`` draws the default mission's world."""
    defaults = MissionSettings()
    parser.add_argument("--level", default=defaults.level, help="task level A, B, C or a level YAML file")
    parser.add_argument("--env-seed", type=checks.non_negative_int, default=defaults.env_seed,
                        help="obstacles, unknown and target lights")
    parser.add_argument("--seed", type=checks.non_negative_int, default=defaults.seed,
                        help="robot start cell and all run randomness")


def add_mission_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags shared by ``lightplace mission`` and ``lightplace graph``."""
    add_seed_arguments(parser)
    parser.add_argument("--steps", type=checks.positive_int, default=MissionSettings.steps,
                        help="mission steps (move + sense)")
    parser.add_argument("--system", choices=list(SYSTEMS), default=DEFAULT_SYSTEM,
                        help="belief, trigger and placer together (docs/concepts.md, The "
                             "systems): proposed = factor graph + Logprob 1.07, baseline = "
                             "residual GP + Every 10, both with the paper's Nelder-Mead placer; "
                             "proposed-improved (default) = proposed with our placer")
    parser.add_argument("--model", choices=MODELS, help="override the system's belief model")
    parser.add_argument("--trigger", choices=TRIGGERS, help="override the system's trigger")
    parser.add_argument("--trigger-param", type=checks.finite_float,
                        help="Logprob alpha (>= 1) or Every-n period (default: the system's)")
    parser.add_argument("--regime", default="default",
                        help="study regime from params/regimes.yaml (default, dim-unknown)")
    parser.add_argument("--trigger-statistic", choices=STATISTICS,
                        help="what Logprob watches (default: authors; docs/concepts.md, Trigger)")
    parser.add_argument("--placer", choices=PLACERS,
                        help="override the system's placement optimiser (improved or the "
                             "paper's nelder-mead)")
    parser.add_argument("--planner", choices=PLANNERS, help="path planner (default: pomcpow)")
    parser.add_argument("--fixed-brightness", type=checks.unit_float, default=0.0,
                        help="brightness in (0, 1] of lights that cannot be dimmed: all of them "
                             "are placed at exactly it; 0 = dimmable")
    parser.add_argument("--max-reconfigurations", type=checks.non_negative_int, default=0,
                        help="re-configurations allowed after the initial one (0 = unlimited)")
    parser.add_argument("--min-steps-between-reconfigurations", type=checks.non_negative_int,
                        default=0, help="steps from one placement to the next at least (0 = any)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")


def settings_from_args(args: argparse.Namespace) -> MissionSettings:
    """Validated settings from the shared flags (MissionError / UsageError naming the flag),
    after checking that a mission on the level's grid fits in memory."""
    trigger = args.trigger or SYSTEMS[args.system][1]
    if args.trigger_param is not None and trigger not in PARAMETRISED_TRIGGERS:
        raise UsageError(f"--trigger-param {args.trigger_param:g}: the {trigger!r} trigger takes "
                         f"no parameter (only {' and '.join(PARAMETRISED_TRIGGERS)} do)")
    settings = MissionSettings.for_system(
        args.system, level=args.level, env_seed=args.env_seed, seed=args.seed,
        steps=args.steps, model=args.model, trigger=args.trigger,
        trigger_param=args.trigger_param, trigger_statistic=args.trigger_statistic,
        placer=args.placer, planner=args.planner, regime=args.regime,
        fixed_brightness=args.fixed_brightness,
        max_reconfigurations=args.max_reconfigurations,
        min_steps_between_reconfigurations=args.min_steps_between_reconfigurations)
    settings.validate()
    checks.level_that_fits("--level", args.level)
    return settings


def _percent(value: float | None) -> str:
    return "undefined" if value is None else f"{100 * value:.1f} %"


def print_summary(result: dict) -> None:
    """The human-readable end of a mission (a ``with_evaluation`` object)."""
    from lightplace_ros.core.evaluation import ORACLE_MAX_FREE_CELLS
    metrics, refs = result["metrics"], result["references"]
    print(f"final RMSE {result['final_rmse']:.3f} after {len(result['rmse_per_step'])} steps "
          f"(mean over steps {metrics['mean_rmse']:.3f}); wall {result['wall_seconds']:.1f} s")
    if refs["oracle"] is None:
        print(f"reference points: all lights off {refs['all_off']:.1f}, floor {refs['floor']:.1f}; "
              f"no oracle above {ORACLE_MAX_FREE_CELLS} free cells")
    else:
        print(f"reference points: all lights off {refs['all_off']:.1f}, floor {refs['floor']:.1f}, "
              f"oracle {refs['oracle']:.1f}; gap closed {_percent(metrics['gap_closed'])}, "
              f"regret {_percent(metrics['regret'])}")
        for name, reason in metrics.get("undefined", {}).items():
            if not name.startswith("mean_"):
                print(f"  {name.replace('_', ' ')} undefined: {reason}")
    print(f"{metrics['reconfigurations']} re-configurations, at steps "
          f"{abbreviated(metrics['reconfiguration_steps'])}")
    most = result["settings"]["max_reconfigurations"]
    apart = result["settings"]["min_steps_between_reconfigurations"]
    if most or apart:
        print(f"re-configuration budget: {most or 'unlimited'} after the initial placement, at least "
              f"{apart} steps apart")
    per_step = sorted(sum(s.values()) for s in result.get("step_seconds", []))
    if per_step:   # in-process runs (a graph run's compute is spread over its nodes)
        print(f"compute per step: median {1e3 * per_step[len(per_step) // 2]:.1f} ms, "
              f"longest {per_step[-1]:.2f} s (a step with a re-configuration)")
    for component, seconds in sorted(result["component_seconds"].items(), key=lambda kv: -kv[1]):
        print(f"  {component:<16} {seconds:8.3f} s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_arguments(parser)


def run(args: argparse.Namespace) -> int:
    settings = settings_from_args(args)
    from lightplace_ros.core.evaluation import with_evaluation
    from lightplace_ros.core.mission import run_mission   # after the checks: seconds of imports
    with progress_bar(args, settings.steps, "mission", "step") as bar:
        result = run_mission(settings, progress=lambda step: bar.update(1))
    result = with_evaluation(result.to_json_dict())
    if args.json:
        print(json.dumps(result))
    else:
        print_summary(result)
    return 0

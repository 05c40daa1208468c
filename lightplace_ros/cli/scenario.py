"""``lightplace scenario``: draw a task-level scenario like the paper's Fig. 1."""
from __future__ import annotations

import argparse

HELP = "draw a task-level scenario like the paper's Fig. 1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--level", default="A", help="A, B, C or a level YAML file (see params/levels)")
    parser.add_argument("--env-seed", type=int, default=0, help="fixes obstacles, unknown and target lights")
    parser.add_argument("--run-seed", type=int, default=0, help="fixes the robot's start cell")
    parser.add_argument("-o", "--output", default="scenario.png", help="figure file (PNG, PDF, SVG)")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.core.light.scenario import ScenarioError, make_scenario
    from lightplace_ros.plots import scenario_figure

    try:
        scenario = make_scenario(args.level, args.env_seed, args.run_seed)
    except ScenarioError as exc:
        print(f"lightplace scenario: {exc}")
        return 2
    scenario_figure(scenario, args.output)
    ratio = scenario.unknown.mean() / scenario.desired.mean()
    print(f"wrote {args.output}: level {scenario.level.name}, {scenario.world.free_cells.size} free cells, "
          f"mean unknown / mean desired = {ratio:.2f}")
    return 0

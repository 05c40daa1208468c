"""``lightplace scenario``: draw a task-level scenario like the paper's Fig. 1.

Takes the seeds of ``lightplace mission`` with the same defaults, so without flags it draws
the world of the default mission.

Writes the figure to ``-o`` (default ``scenario.png``) and prints one line: the file, the
level, its free cells and the ratio of mean unknown to mean desired light. Exits 0 once the
figure is written, 2 for a bad level, seed or figure name (checked before drawing).
"""
from __future__ import annotations

import argparse

from lightplace_ros.cli import checks
from lightplace_ros.cli.mission import add_seed_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_seed_arguments(parser)
    parser.add_argument("-o", "--output", default="scenario.png",
                        help=f"figure file ({', '.join(checks.FIGURE_EXTENSIONS)})")


def run(args: argparse.Namespace) -> int:
    output = checks.output_file("-o", args.output, checks.FIGURE_EXTENSIONS)
    checks.level_that_fits("--level", args.level)
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.plots import scenario_figure

    scenario = make_scenario(args.level, args.env_seed, args.seed)
    scenario_figure(scenario, output)
    ratio = scenario.unknown.mean() / scenario.desired.mean()
    print(f"wrote {output}: level {scenario.level.name}, {scenario.world.free_cells.size} free cells, "
          f"mean unknown / mean desired = {ratio:.2f}")
    return 0

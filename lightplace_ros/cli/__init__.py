"""The ``lightplace`` command: one subcommand per module in this package.

Each subcommand module exposes ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported only when their subcommand runs, so
``lightplace --help`` stays fast and a subcommand never pays for another's imports.
"""
from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand name -> (module under lightplace_ros.cli, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "bench": ("bench", "print a table of component costs (and whole-mission time)"),
    "scenario": ("scenario", "draw a task-level scenario like the paper's Fig. 1"),
    "mission": ("mission", "run one simulated mission in-process and print its result"),
    "launch": ("launch", "start a node graph, each node its own process, isolated"),
    "smoke": ("smoke", "run the two-node smoke graph (message + action) and report"),
    "graph": ("graph", "run a simulated mission through the ROS 2 node graph"),
    "record": ("record", "record topics of a live graph to a rosbag2-compatible MCAP file"),
    "replay": ("replay", "republish a recorded MCAP bag, or rebuild its beliefs offline"),
    "bag-info": ("bag_info", "summarise an MCAP bag: topics, types, counts, steps, configurations"),
    "calibrate": ("calibrate", "fit the light intensity constant (and reflectivity) from readings"),
    "operator": ("operator", "the operator placement prompt that serves light configurations (field)"),
    "experiment": ("experiment", "reproduce the paper's experiments: runs, CSV, figures, summary"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lightplace", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    args, rest = parser.parse_known_args(argv)
    module_name, help_text = SUBCOMMANDS[args.command]
    module = importlib.import_module(f"lightplace_ros.cli.{module_name}")
    command_parser = argparse.ArgumentParser(prog=f"lightplace {args.command}", description=help_text)
    module.add_arguments(command_parser)
    return int(module.run(command_parser.parse_args(rest)) or 0)


if __name__ == "__main__":
    sys.exit(main())

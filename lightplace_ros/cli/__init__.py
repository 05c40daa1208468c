"""The ``lightplace`` command: one subcommand per module in this package.

Each subcommand module exposes ``add_arguments(parser)`` and ``run(args) -> int``. Modules
are imported only when their subcommand runs, so ``lightplace --help`` stays fast and a
subcommand never pays for another's imports. Every subcommand runs inside the error boundary
(``boundary.py``: one line per error, exit 2 usage / 1 runtime / 130 Ctrl-C) and takes the
common flags ``--debug``, ``-v/--verbose`` and ``-q/--quiet``.
"""
from __future__ import annotations

import importlib
import importlib.metadata
import sys

from lightplace_ros.cli.boundary import Parser, UsageError, run_guarded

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
    "config": ("config", "make the field config folder (field params and level file) to edit"),
    "operator": ("operator", "the operator placement prompt that serves light configurations (field)"),
    "field": ("field", "run a field mission on the robot: run folder, bag, survey, result, resume"),
    "rehearse": ("rehearse", "rehearse the field mission against stand-ins of base, sensor, operator"),
    "field-report": ("field_report", "compare finished field runs: figure and table of their errors"),
    "resume": ("resume", "resume a paused mission (calls the nodes' resume services)"),
    "experiment": ("experiment", "reproduce the paper's experiments: runs, CSV, figures, summary"),
    "field-study": ("field_study", "rehearse the paper's four field runs over seeds and check its field claims"),
}
#: the subcommands that start ROS (rclpy in this process, or node processes): their
#: environment is checked once, before they run (``ros_env.environment_problem``)
ROS_COMMANDS = ("graph", "launch", "smoke", "record", "replay", "operator", "field", "rehearse",
                "resume")


def version() -> str:
    try:
        return importlib.metadata.version("lightplace_ros")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def add_common_arguments(parser: Parser) -> None:
    """``--debug``, ``-v`` and ``-q``: accepted by every subcommand (and before it)."""
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error (for bug reports)")
    loudness = parser.add_mutually_exclusive_group()
    loudness.add_argument("-v", "--verbose", action="count", default=0,
                          help="say more (graph commands: echo the nodes' output)")
    loudness.add_argument("-q", "--quiet", action="store_true",
                          help="print only results and errors (no status lines, no progress bar)")


def subcommand_parser(name: str):
    """The subcommand's module and the parser ``lightplace <name>`` parses its flags with."""
    module_name, help_text = SUBCOMMANDS[name]
    module = importlib.import_module(f"lightplace_ros.cli.{module_name}")
    parser = Parser(prog=f"lightplace {name}", description=module.__doc__ or help_text)
    module.add_arguments(parser)
    add_common_arguments(parser)
    return module, parser


def _parse_and_run(argv: list[str], prog: list[str]) -> int:
    parser = Parser(prog="lightplace", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"lightplace {version()}")
    add_common_arguments(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (_, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    common, rest = parser.parse_known_args(argv)
    prog[0] = f"lightplace {common.command}"
    module, command_parser = subcommand_parser(common.command)
    # ROS's own arguments go to a command that takes them (``ros_args``) as they are:
    # argparse would read ``--ros-args -r ...`` as unknown flags of ours
    rest, ros_args = (rest, []) if "--ros-args" not in rest else \
        (rest[:rest.index("--ros-args")], rest[rest.index("--ros-args"):])
    args = command_parser.parse_args(rest)
    if ros_args:
        if not hasattr(args, "ros_args"):
            raise UsageError("takes no ROS arguments (--ros-args ...)")
        args.ros_args = ros_args
    args.debug = args.debug or common.debug
    args.verbose = args.verbose + common.verbose
    args.quiet = args.quiet or common.quiet
    if common.command in ROS_COMMANDS and not getattr(args, "rebuild_belief", False):
        check_ros_environment(args)
    if ros_args:
        check_ros_args(ros_args)
    return module.run(args)


def check_ros_args(ros_args: list[str]) -> None:
    """UsageError (one line, exit 2) for ROS arguments rcl would refuse when the command
    starts ROS (an unknown flag, a remap or parameter rule it cannot parse, a params file it
    cannot read), or for words left after them that are not ROS arguments; checked here with
    rcl's own parser (no ROS context needed), before the command runs."""
    from rclpy._rclpy_pybind11 import RCLInvalidROSArgsError, UnknownROSArgsError
    from rclpy.utilities import remove_ros_args
    try:
        left = remove_ros_args(["lightplace", *ros_args])[1:]
    except UnknownROSArgsError as exc:
        raise UsageError(f"unknown ROS argument(s) after --ros-args: {exc}") from None
    except RCLInvalidROSArgsError as exc:
        reason = str(exc).removeprefix("Failed to parse ROS arguments: ").split(", at /")[0]
        raise UsageError(f"--ros-args: {reason}") from None
    if left:
        raise UsageError(f"--ros-args: {' '.join(left)!r} is not a ROS argument")


def check_ros_environment(args) -> None:
    """UsageError (one line, exit 2) for an environment ROS cannot start in; the ROS_DOMAIN_ID
    variable is not looked at when ``--domain-id`` replaces it."""
    from lightplace_ros.ros_env import environment_problem
    problem = environment_problem(domain_from_flag=getattr(args, "domain_id", None) is not None)
    if problem:
        raise UsageError(problem)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    prog = ["lightplace"]
    return run_guarded(prog, lambda: _parse_and_run(argv, prog), debug="--debug" in argv)


if __name__ == "__main__":
    sys.exit(main())

"""``lightplace launch GRAPH.yaml``: start a node graph, each node its own isolated process.

Runs until a node marked ``on_exit: shutdown`` finishes, a node dies (exit 1, naming it),
``--timeout`` passes (exit 1), or Ctrl-C (which stops the graph SIGINT -> SIGTERM -> SIGKILL
and, being the normal way to end a graph that runs until stopped, exits 0). Node output is
echoed on stderr unless ``-q``.

Prints the one-line outcome, ``lightplace launch: <what ended the graph> (<seconds> s)``, on
stdout, or on stderr with the failed node's last stderr lines. Node logs go to the run folder
(a temporary one, printed at the start and removed at the end unless ``--keep-run-dir``,
``--run-dir DIR`` or a failure). Exit 2 for a graph file that cannot be run (one line naming
the node or key).
"""
from __future__ import annotations

import argparse
import contextlib
import sys

from lightplace_ros.cli import checks
from lightplace_ros.cli.console import add_run_dir_arguments, run_folder, status
from lightplace_ros.launcher import Launcher, NodeFailed, RunResult, load_graph


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", help="graph file (YAML: nodes: [{name, module|command, "
                                      "params_file, parameters, remaps, env, on_exit, "
                                      "respawn, restart_with}])")
    add_run_arguments(parser)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The isolation and lifetime options every graph-running subcommand shares."""
    add_isolation_arguments(parser)
    add_run_dir_arguments(parser)
    add_timeout_argument(parser)


#: where a graph runs without --domain-id and $ROS_DOMAIN_ID: an isolated, random domain
RANDOM_DOMAIN = "a free-looking random one"
#: ... or, on the real robot, ROS's default domain, where the Kobuki driver beside it runs
ROBOT_DOMAIN = "0, ROS's default, where the Kobuki driver started beside it runs"


def add_isolation_arguments(parser: argparse.ArgumentParser, fallback: str = RANDOM_DOMAIN) -> None:
    """Which ROS domain the graph runs in and how far its discovery reaches; ``fallback`` says
    which domain is used without ``--domain-id`` and ``$ROS_DOMAIN_ID``."""
    parser.add_argument("--domain-id", type=checks.domain_id, default=None,
                        help=f"ROS_DOMAIN_ID for the run (default: $ROS_DOMAIN_ID when set, else "
                             f"{fallback})")
    parser.add_argument("--discovery", default="LOCALHOST",
                        choices=("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT"),
                        help="ROS_AUTOMATIC_DISCOVERY_RANGE (SUBNET for a robot + workstation)")


def add_timeout_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--timeout", type=checks.positive_float, default=None,
                        help="stop the graph and fail after this many seconds")


def _echo(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def started_graph(graph, args: argparse.Namespace):
    """A Launcher for ``graph`` configured from the shared run arguments, in its run folder."""
    domain_id = checks.requested_domain_id(args.domain_id)
    with run_folder(args, "lightplace_run_") as folder:
        launcher = Launcher(graph, domain_id=domain_id, run_dir=folder.path,
                            discovery_range=args.discovery, echo=None if args.quiet else _echo)
        status(args, f"lightplace launch: {len(launcher.nodes)} nodes, ROS_DOMAIN_ID="
                     f"{launcher.domain_id}")
        try:
            yield launcher
        finally:
            result = launcher.stop()
            if not result.ok:
                folder.failed()


def execute(launcher: Launcher, timeout: float | None, interrupt_stops: bool = True) -> RunResult:
    """Run to the end; Ctrl-C stops the graph cleanly and counts as a normal stop, unless not
    ``interrupt_stops`` (a graph whose end is its result: then Ctrl-C is an interruption,
    exit 130, after ``started_graph`` stopped it)."""
    try:
        return launcher.run(timeout=timeout)
    except KeyboardInterrupt:
        if not interrupt_stops:
            raise
        return launcher.stop()
    except NodeFailed as exc:
        return exc.result


def report(result: RunResult, command: str = "launch") -> int:
    """Print the one-line outcome (plus the failed node's stderr tail); the exit code."""
    stream = sys.stdout if result.ok else sys.stderr
    print(f"lightplace {command}: {result.message} ({result.duration_s:.1f} s)", file=stream)
    if result.stderr_tail:
        print("  " + result.stderr_tail.replace("\n", "\n  "), file=stream)
    return 0 if result.ok else 1


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.cli.field_checks import check_graph_values
    graph = load_graph(args.graph)
    check_graph_values(graph)
    with started_graph(graph, args) as launcher:
        return report(execute(launcher, args.timeout))

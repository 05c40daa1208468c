"""``lightplace launch GRAPH.yaml``: start a node graph, each node its own isolated process.

Runs until a node marked ``on_exit: shutdown`` finishes, a node dies (exit 1, naming it),
``--timeout`` passes, or Ctrl-C (which stops the graph SIGINT -> SIGTERM -> SIGKILL).
"""
from __future__ import annotations

import argparse
import sys

from lightplace_ros import ros_env
from lightplace_ros.launcher import Launcher, NodeFailed, RunResult, load_graph

HELP = "start a node graph, each node its own process, isolated"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", help="graph file (YAML: nodes: [{name, module|command, "
                                      "params_file, parameters, remaps, env, on_exit}])")
    add_run_arguments(parser)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The isolation and lifetime options every graph-running subcommand shares."""
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID for the run (default: $ROS_DOMAIN_ID when set, else a "
                             "free-looking random one)")
    parser.add_argument("--discovery", default="LOCALHOST",
                        choices=("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT"),
                        help="ROS_AUTOMATIC_DISCOVERY_RANGE (default LOCALHOST; SUBNET to "
                             "reach a robot)")
    parser.add_argument("--run-dir", default=None,
                        help="directory for ROS logs and node outputs (default: a new temp dir)")
    parser.add_argument("--timeout", type=float, default=None,
                        help="stop the graph and fail after this many seconds")
    parser.add_argument("--quiet", action="store_true", help="do not echo node output")


def start_launcher(graph, args: argparse.Namespace) -> Launcher:
    """A Launcher for ``graph`` configured from the shared run arguments. ValueError for a
    bad domain id."""
    return Launcher(graph, domain_id=ros_env.requested_domain_id(args.domain_id),
                    run_dir=args.run_dir,
                    discovery_range=args.discovery, echo=None if args.quiet else print)


def execute(launcher: Launcher, timeout: float | None) -> RunResult:
    """Run to the end; Ctrl-C stops the graph cleanly and counts as a normal stop."""
    print(f"lightplace launch: {len(launcher.nodes)} nodes, ROS_DOMAIN_ID="
          f"{launcher.domain_id}, run dir {launcher.run_dir}", flush=True)
    try:
        return launcher.run(timeout=timeout)
    except KeyboardInterrupt:
        return launcher.stop()


def report(result: RunResult) -> int:
    """Print the one-line outcome (plus the failed node's stderr tail); the exit code."""
    stream = sys.stdout if result.ok else sys.stderr
    print(f"lightplace launch: {result.message} ({result.duration_s:.1f} s)", file=stream)
    if result.stderr_tail:
        print("  " + result.stderr_tail.replace("\n", "\n  "), file=stream)
    return 0 if result.ok else 1


def run(args: argparse.Namespace) -> int:
    try:
        launcher = start_launcher(load_graph(args.graph), args)
        return report(execute(launcher, args.timeout))
    except ValueError as exc:  # a GraphError, or a bad domain id
        print(f"lightplace launch: {exc}", file=sys.stderr)
        return 2
    except NodeFailed as exc:
        return report(exc.result)

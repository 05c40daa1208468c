"""``lightplace graph``: a simulated mission through the ROS 2 node graph (headless).

Same flags and the same JSON as ``lightplace mission``; the in-process mission is the oracle
the graph reproduces for the same seeds.
"""
from __future__ import annotations

import argparse
import sys

from lightplace_ros.cli.mission import (add_mission_arguments, print_summary, settings_from_args,
                                        with_evaluation)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_arguments(parser)
    parser.add_argument("--timeout", type=float, default=3600.0, help="give up after this many seconds")
    parser.add_argument("--figure", default="mission.png",
                        help="write the result picture here (not with --json); '' for none")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID of the nodes (default: $ROS_DOMAIN_ID when set, "
                             "else a free-looking random one)")
    parser.add_argument("--verbose", action="store_true", help="echo the nodes' output")
    parser.add_argument("--record", metavar="BAG.mcap", default=None,
                        help="record the whole mission to this rosbag2-compatible MCAP bag")


def run(args: argparse.Namespace) -> int:
    import json

    from lightplace_ros.core.light.scenario import ScenarioError, make_scenario
    from lightplace_ros.graph import run_graph
    from lightplace_ros.ros_env import requested_domain_id

    settings = settings_from_args(args, "graph")
    if settings is None:
        return 2
    try:  # a level file mistake as one line here rather than a traceback from every node
        make_scenario(settings.level, settings.env_seed, settings.seed, settings.regime)
    except ScenarioError as exc:
        print(f"lightplace graph: {exc}", file=sys.stderr)
        return 2
    try:
        domain_id = requested_domain_id(args.domain_id)
    except ValueError as exc:
        print(f"lightplace graph: {exc}", file=sys.stderr)
        return 2
    # how to watch the run from another terminal (on stderr with --json: stdout is the result)
    print(f"ROS_DOMAIN_ID={domain_id}; to attach: ROS_DOMAIN_ID={domain_id} ros2 topic echo "
          f"/step_report", file=sys.stderr if args.json else sys.stdout, flush=True)
    if not args.json:
        print(f"running level {settings.level}, env {settings.env_seed}, seed {settings.seed}, "
              f"{settings.steps} steps through the node graph ...", flush=True)
    try:
        result = run_graph(settings, timeout=args.timeout, echo=print if args.verbose else None,
                           record=args.record, domain_id=domain_id)
    except (RuntimeError, TimeoutError) as exc:
        print(f"lightplace graph: {exc}", file=sys.stderr)
        return 1
    result = with_evaluation(result)
    if args.json:
        print(json.dumps(result))
        return 0
    print_summary(result)
    if args.figure:
        from lightplace_ros.plots import mission_figure
        mission_figure(result, args.figure)
        print(f"picture of the result: {args.figure}")
    return 0

"""``lightplace graph``: a simulated mission through the ROS 2 node graph (headless).

Same flags and the same JSON as ``lightplace mission``; the graph equals the in-process
mission for the same seeds. Node output goes to the run folder (``-v`` echoes it
on stderr); a progress bar follows the sim's steps.

Prints on stdout the summary or the ``--json`` object of ``lightplace mission``; stderr gets the
run's ``ROS_DOMAIN_ID`` with the line to attach from another terminal, and the run folder
(temporary, removed at the end unless ``--keep-run-dir``, ``--run-dir`` or a failure). Writes
``mission.png`` (or ``--figure F``; none with ``--json`` unless ``--figure`` is given) and with
``--record`` the mission's bag. Exits 0 with the result, 1 when a node dies or ``--timeout``
passes (naming the node, with its last stderr lines), 2 for a bad flag, level or output path
(checked before any node starts), 130 after Ctrl-C once the nodes are stopped.
"""
from __future__ import annotations

import argparse
import json
import sys

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed
from lightplace_ros.cli.console import add_run_dir_arguments, progress_bar, run_folder, status
from lightplace_ros.cli.mission import add_mission_arguments, print_summary, settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_arguments(parser)
    parser.add_argument("--timeout", type=checks.positive_float, default=3600.0,
                        help="give up after this many seconds")
    parser.add_argument("--figure", default=None,
                        help="write the result picture here; '' for none (default: mission.png, "
                             "none with --json; --json --figure F writes both)")
    parser.add_argument("--domain-id", type=checks.domain_id, default=None,
                        help="ROS_DOMAIN_ID of the nodes (default: $ROS_DOMAIN_ID when set, "
                             "else a free-looking random one)")
    parser.add_argument("--record", metavar="BAG.mcap", default=None,
                        help="record the whole mission to this rosbag2-compatible MCAP bag")
    parser.add_argument("--foxglove", nargs="?", type=checks.tcp_port, const=8765,
                        default=None, metavar="PORT",
                        help="serve the graph's topics to the Foxglove app on "
                             "ws://127.0.0.1:PORT (default port 8765)")
    parser.add_argument("--no-cpu-pinning", action="store_true",
                        help="leave the node processes to the scheduler (on a 2-CPU machine "
                             "they are pinned: belief and planner on one CPU, the rest on the "
                             "other)")
    add_run_dir_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.graph import run_graph

    settings = settings_from_args(args)
    figure = ("" if args.json else "mission.png") if args.figure is None else args.figure
    figure = figure and checks.output_file("--figure", figure, checks.FIGURE_EXTENSIONS)
    record = args.record and checks.output_file("--record", args.record, checks.BAG_EXTENSIONS)
    if args.run_dir:
        checks.output_folder("--run-dir", args.run_dir)
    # a level file mistake as one line here rather than a traceback from every node
    make_scenario(settings.level, settings.env_seed, settings.seed, settings.regime)
    domain_id = checks.requested_domain_id(args.domain_id)
    # how to watch the run from another terminal (stderr: stdout is the result)
    status(args, f"ROS_DOMAIN_ID={domain_id}; to attach: ROS_DOMAIN_ID={domain_id} lightplace record "
                 f"-o live.mcap (then lightplace bag-info live.mcap; a full ROS install: "
                 f"ROS_DOMAIN_ID={domain_id} ros2 topic echo /step_report)")
    status(args, f"running level {settings.level}, env {settings.env_seed}, seed {settings.seed}, "
                 f"{settings.steps} steps through the node graph ...")
    echo = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    with run_folder(args, "lightplace_graph_") as folder, \
            progress_bar(args, settings.steps, "graph", "step") as bar:
        def progress(step: int) -> None:
            if step > bar.n:
                bar.update(step - bar.n)
        try:
            result = run_graph(settings, timeout=args.timeout, echo=echo, run_dir=folder.path,
                               record=record, progress=progress, domain_id=domain_id,
                               pin_cpus=not args.no_cpu_pinning, foxglove=args.foxglove)
        except RuntimeError as exc:
            folder.failed()
            raise CommandFailed(str(exc)) from None
    if args.json:   # the monitor's result: with its references and metrics
        print(json.dumps(result))
    else:
        print_summary(result)
    if figure:
        from lightplace_ros.plots import mission_figure
        mission_figure(result, figure)
        print(f"picture of the result: {figure}", file=sys.stderr if args.json else sys.stdout)
    return 0

"""``lightplace smoke``: run the two-node smoke graph (launch/smoke.yaml) and report.

The talker publishes a lightplace_msgs/Measurement and serves the ApplyConfiguration action;
the listener takes the measurement, sends a goal, waits for its result and exits. Checks the whole chain: the
interface package, rclpy, Fast DDS discovery, and the launcher's isolation.

Prints on stdout that both worked, with the listener's output, and the one-line outcome; on a
failure the outcome and the failed node's last stderr lines go to stderr. Node logs go to the
run folder (temporary unless ``--run-dir``; kept after a failure). Exits 0 when the listener
got its measurement and its goal's result, 1 when a node failed or ``--timeout`` passed, 130
after Ctrl-C.
"""
from __future__ import annotations

import argparse

from lightplace_ros import ros_env
from lightplace_ros.cli.launch import add_run_arguments, execute, report, started_graph
from lightplace_ros.launcher import load_graph

GRAPH = "launch/smoke.yaml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser)
    parser.set_defaults(timeout=60.0)


def run(args: argparse.Namespace) -> int:
    with started_graph(load_graph(ros_env.share_file(GRAPH)), args) as launcher:
        result = execute(launcher, args.timeout, interrupt_stops=False)
        if result.ok:
            print("smoke: talker -> listener Measurement and listener -> talker "
                  "ApplyConfiguration both worked:")
            for line in launcher.stdout("listener").splitlines():
                print(f"  {line}")
        return report(result, "smoke")

"""``lightplace resume``: continue a paused mission (a failed goal, an operator's abort, a
prompt timeout).

Finds the graph's ``*/resume`` services (std_srvs/srv/Trigger: the planner's and the placer's,
``nodes/_pause.py``), calls every one found and prints one line per node: what it did, or
"not paused". It waits until both the planner's and the placer's are discovered (or the timeout
passes): discovery on a loaded robot laptop can bring the second one seconds after the first. Exits 0 when a node resumed, 1 when none was paused or no such service was found
within ``--timeout``. Run it in the graph's ROS domain (``--domain-id``, else
``$ROS_DOMAIN_ID``). Why a node paused: its error line on the screen of ``lightplace field``
(or in its log), and on ``/planner/paused`` / ``/placer/paused`` (with a full ROS install:
``ros2 topic echo /planner/paused``).
"""
from __future__ import annotations

import argparse
import os
import time

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed

SERVICE_TYPE = "std_srvs/srv/Trigger"
SUFFIX = "/resume"
#: the nodes of every lightplace graph that can pause (any namespace)
PAUSABLE_NODES = ("planner", "placer")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--domain-id", type=checks.domain_id, default=None,
                        help="ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID, else 0)")
    parser.add_argument("--timeout", type=checks.positive_float, default=10.0,
                        help="seconds to find the services and get their answers")


def run(args: argparse.Namespace) -> int:
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node(f"lightplace_resume_{os.getpid()}", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        answers = _call_all(node, executor, time.monotonic() + args.timeout, args.timeout)
    finally:
        rclpy.try_shutdown(context=context)
    for name, (resumed, message) in answers.items():
        print(f"{name}: {'resumed: ' if resumed else ''}{message}", flush=True)
    if not any(resumed for resumed, _ in answers.values()):
        raise CommandFailed("no node was paused")
    return 0


def _services(node) -> list[str]:
    return sorted(name for name, types in node.get_service_names_and_types()
                  if name.endswith(SUFFIX) and SERVICE_TYPE in types)


def _all_pausable_found(names: list[str]) -> bool:
    nodes = {name[:-len(SUFFIX)].rsplit("/", 1)[-1] for name in names}
    return all(pausable in nodes for pausable in PAUSABLE_NODES)


def _call_all(node, executor, deadline: float, timeout: float) -> dict[str, tuple[bool, str]]:
    """node name -> (resumed, message) for every resume service found before ``deadline``."""
    from std_srvs.srv import Trigger

    while time.monotonic() < deadline and not _all_pausable_found(_services(node)):
        executor.spin_once(timeout_sec=0.05)
    names = _services(node)
    if not names:
        raise CommandFailed(f"no resume service found in ROS_DOMAIN_ID "
                            f"{os.environ.get('ROS_DOMAIN_ID', '0')} within {timeout:g} s")
    clients = {name: node.create_client(Trigger, name) for name in names}
    while time.monotonic() < deadline and not all(c.service_is_ready() for c in clients.values()):
        executor.spin_once(timeout_sec=0.05)
    calls = {name: client.call_async(Trigger.Request()) for name, client in clients.items()
             if client.service_is_ready()}
    while time.monotonic() < deadline and not all(f.done() for f in calls.values()):
        executor.spin_once(timeout_sec=0.05)
    answers = {}
    for name in names:
        future = calls.get(name)
        answer = future.result() if future is not None and future.done() else None
        answers[name[:-len(SUFFIX)].lstrip("/")] = (
            (False, f"no answer within {timeout:g} s") if answer is None
            else (answer.success, answer.message))
    return answers

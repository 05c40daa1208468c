"""``lightplace replay run.mcap [--rate R | --fast] [--topics ...]``: republish a recorded bag
into a live graph (raw CDR bytes, the recorded QoS, the recorded timing divided by R), or
``--rebuild-belief``: recompute the belief offline from the recorded configurations and
measurements and print the max difference to the recorded beliefs (no ROS needed)."""
from __future__ import annotations

import argparse
import sys
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="an .mcap bag")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    speed.add_argument("--fast", action="store_true", help="publish as fast as possible")
    parser.add_argument("--topics", nargs="+", default=None, help="only these topics")
    parser.add_argument("--linger", type=float, default=1.0,
                        help="seconds to stay up after the last message (late joiners)")
    parser.add_argument("--rebuild-belief", action="store_true",
                        help="rebuild the belief offline and compare with the recorded one")
    parser.add_argument("--allow-truncated", action="store_true",
                        help="use a bag cut off by a crash up to its last complete chunk")
    for flag, kind in (("--level", str), ("--env-seed", int), ("--seed", int), ("--model", str)):
        parser.add_argument(flag, type=kind, default=None,
                            help="override the mission setting recorded in the bag (--rebuild-belief)")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.bag.reader import BagError
    if not args.fast and not args.rate > 0:
        print("lightplace replay: --rate must be > 0", file=sys.stderr)
        return 2
    try:
        return _rebuild(args) if args.rebuild_belief else _replay(args)
    except BagError as exc:
        print(f"lightplace replay: {exc}", file=sys.stderr)
        return 1


def _rebuild(args) -> int:
    from lightplace_ros.bag.rebuild import rebuild
    overrides = {"level": args.level, "env_seed": args.env_seed, "seed": args.seed, "model": args.model}
    r = rebuild(args.bag, overrides, allow_truncated=args.allow_truncated)
    s = r["settings"]
    print(f"rebuilt the {s.model} belief of level {s.level} (env {s.env_seed}, seed {s.seed}) "
          f"up to step {r['final_step']}, configuration {r['final_config_id']}")
    print(f"compared {r['compared']} of {r['recorded']} recorded beliefs: "
          f"max |mean diff| {r['max_mean_diff']:.3g}, max |std diff| {r['max_std_diff']:.3g}")
    return 0 if r["compared"] else 1


def _replay(args) -> int:
    from lightplace_ros.bag.reader import BagContents, read_messages
    contents = BagContents()
    messages = sorted(read_messages(args.bag, topics=args.topics, allow_truncated=args.allow_truncated,
                                    contents=contents), key=lambda m: m.log_time_ns)
    if not messages:
        print("lightplace replay: no messages to replay", file=sys.stderr)
        return 1
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node("lightplace_replay")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        publishers = _publishers(node, contents, messages)
        start_wall, start_log = time.monotonic(), messages[0].log_time_ns
        for m in messages:
            if not args.fast:
                due = start_wall + (m.log_time_ns - start_log) / 1e9 / args.rate
                while (wait := due - time.monotonic()) > 0:
                    executor.spin_once(timeout_sec=min(wait, 0.05))
            publishers[m.topic].publish(m.data)
        print(f"replayed {len(messages)} messages on {len(publishers)} topics", flush=True)
        end = time.monotonic() + args.linger
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _publishers(node, contents, messages) -> dict:
    """One publisher per topic with the first recorded offered QoS; a depth that holds every
    recorded message of a transient-local topic, so late joiners get the whole history."""
    from collections import Counter

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from lightplace_ros.bag.schema import parse_qos_yaml
    from lightplace_ros.nodes.recorder_node import message_class
    counts = Counter(m.topic for m in messages)
    out = {}
    for topic in counts:
        offered = parse_qos_yaml(contents.channel_metadata[topic].get("offered_qos_profiles", ""))
        first = offered[0] if offered else {}
        qos = QoSProfile(depth=max(10, counts[topic], int(first.get("depth") or 0)),
                         durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if first.get("durability") == "transient_local" else DurabilityPolicy.VOLATILE,
                         reliability=ReliabilityPolicy.BEST_EFFORT
                         if first.get("reliability") == "best_effort" else ReliabilityPolicy.RELIABLE)
        out[topic] = node.create_publisher(message_class(contents.types[topic]), topic, qos)
    return out

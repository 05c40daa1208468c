"""``lightplace replay run.mcap [--rate R | --fast] [--topics ...]``: republish a recorded bag
into a live graph (raw CDR bytes, the recorded QoS, the recorded timing divided by R), or
``--rebuild-belief``: recompute the belief offline from the recorded configurations and
measurements and print the max difference to the recorded beliefs (no ROS needed).

Playback prints how many messages it replayed on how many topics and stays up ``--linger``
seconds for late joiners; exit 0, 1 for a bag with no messages (on ``--topics``) or a damaged
one (one line naming the file; ``--allow-truncated`` reads a bag cut off by a crash), 2 for a
topic whose type is not installed or was recorded with another definition. The rebuild prints
the belief it rebuilt and the max mean and std differences; exit 0 when they are within
1e-6, 1 when they differ, the bag has no belief to compare or the ``--level``/``--env-seed``/
``--seed``/``--model`` overrides do not fit the bag's world. Writes no file.
"""
from __future__ import annotations

import argparse
import time

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed, UsageError


#: the largest difference between rebuilt and recorded means and stds that counts as equal
REBUILD_TOLERANCE = 1e-6
#: mission settings --rebuild-belief may override: flag -> (settings field, argparse type)
OVERRIDES = {"--level": ("level", str), "--env-seed": ("env_seed", checks.non_negative_int),
             "--seed": ("seed", checks.non_negative_int), "--model": ("model", str)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from lightplace_ros.core.settings import MODELS
    parser.add_argument("bag", nargs="?", help="an .mcap bag (may also follow --topics)")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=checks.positive_float, default=None,
                       help="playback speed factor (default: 1)")
    speed.add_argument("--fast", action="store_true", help="publish as fast as possible")
    parser.add_argument("--topics", nargs="+", default=None, help="only these topics")
    parser.add_argument("--linger", type=checks.non_negative_float, default=1.0,
                        help="seconds to stay up after the last message (late joiners)")
    parser.add_argument("--rebuild-belief", action="store_true",
                        help="rebuild the belief offline and compare with the recorded one; "
                             f"exit 1 if they differ by more than {REBUILD_TOLERANCE:g}")
    parser.add_argument("--allow-truncated", action="store_true",
                        help="use a bag cut off by a crash up to its last complete chunk")
    for flag, (name, kind) in OVERRIDES.items():
        parser.add_argument(flag, type=kind, default=None, choices=MODELS if name == "model" else None,
                            help="override the mission setting recorded in the bag (--rebuild-belief)")


def _bag_after_topics(args: argparse.Namespace) -> None:
    """``replay --topics /a /b run.mcap``: ``--topics`` took the bag too. A topic name has no
    dot, so a last word ending in ``.mcap`` is the bag."""
    if args.bag is None and args.topics and args.topics[-1].lower().endswith(".mcap"):
        args.bag = args.topics.pop()
    if args.bag is None:
        raise UsageError("the following arguments are required: bag")
    if args.topics == []:
        raise UsageError("--topics needs at least one topic before the bag")
    checks.topic_names("--topics", args.topics)


def run(args: argparse.Namespace) -> int:
    _bag_after_topics(args)
    if args.rebuild_belief:
        playback = [flag for flag, given in (("--rate", args.rate is not None), ("--fast", args.fast),
                                             ("--topics", args.topics is not None)) if given]
        if playback:
            raise UsageError(f"{playback[0]} is for playback; --rebuild-belief publishes nothing")
        return _rebuild(args)
    overrides = [flag for flag, (name, _) in OVERRIDES.items() if getattr(args, name) is not None]
    if overrides:
        raise UsageError(f"{overrides[0]} overrides a setting for --rebuild-belief only")
    return _replay(args)


def _rebuild(args) -> int:
    from lightplace_ros.bag.rebuild import rebuild
    overrides = {name: getattr(args, name) for name, _ in OVERRIDES.values()}
    r = rebuild(args.bag, overrides, allow_truncated=args.allow_truncated)
    s = r["settings"]
    print(f"rebuilt the {s.model} belief of level {s.level} (env {s.env_seed}, seed {s.seed}) "
          f"up to step {r['final_step']}, configuration {r['final_config_id']}")
    print(f"compared {r['compared']} of {r['recorded']} recorded beliefs: "
          f"max |mean diff| {r['max_mean_diff']:.3g}, max |std diff| {r['max_std_diff']:.3g}")
    if not r["compared"]:
        raise CommandFailed("no recorded belief to compare with")
    if not max(r["max_mean_diff"], r["max_std_diff"]) <= REBUILD_TOLERANCE:
        raise CommandFailed(f"the rebuilt beliefs differ from the recorded ones by more than "
                            f"{REBUILD_TOLERANCE:g}")
    return 0


def _replay(args) -> int:
    from lightplace_ros.bag.decode import decode_all
    from lightplace_ros.bag.reader import BagContents, read_messages
    contents = BagContents()
    messages = sorted(read_messages(args.bag, topics=args.topics, allow_truncated=args.allow_truncated,
                                    contents=contents), key=lambda m: m.log_time_ns)
    if not messages:
        raise CommandFailed("no messages to replay" + (f" on {' '.join(args.topics)}" if args.topics else ""))
    _check_layouts(args.bag, contents, {m.topic for m in messages})
    # every message decoded before the first is published: a damaged one fails here, not after
    # half the bag went out (what is published is the recorded bytes)
    decode_all(args.bag, contents, messages)
    rate = args.rate or 1.0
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
                due = start_wall + (m.log_time_ns - start_log) / 1e9 / rate
                while (wait := due - time.monotonic()) > 0:
                    executor.spin_once(timeout_sec=min(wait, 0.05))
            publishers[m.topic].publish(m.data)
        print(f"replayed {len(messages)} messages on {len(publishers)} topics", flush=True)
        end = time.monotonic() + args.linger
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _check_layouts(bag: str, contents, topics: set[str]) -> None:
    """UsageError naming the topics whose type this install lacks, or whose lightplace_msgs
    type was recorded with another definition than this install's: replayed, their payloads
    would be misread."""
    from lightplace_ros.bag.schema import installed, same_layout
    missing = sorted(topic for topic in topics if not installed(contents.types[topic]))
    if missing:
        raise UsageError(f"{bag}: {missing[0]} has type {contents.types[missing[0]] or '(none)'!r}, "
                         "which is not installed here; leave it out with --topics")
    stale = sorted(topic for topic in topics if contents.types[topic].startswith("lightplace_msgs/")
                   and not same_layout(contents.types[topic],
                                       contents.schemas.get(contents.types[topic], "")))
    if stale:
        raise UsageError(f"{bag}: {', '.join(stale)} recorded with another definition of "
                         f"{contents.types[stale[0]]} than this install's (a bag from before the "
                         "message changed); replayed, it would be misread. Leave it out with "
                         "--topics, or use --rebuild-belief, which decodes with the bag's own "
                         "definitions")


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

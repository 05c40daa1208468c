"""``lightplace record -o run.mcap [topics]``: record a live graph to a rosbag2-compatible MCAP
bag until Ctrl-C (runs the recorder node in this process; no topics = every topic found).

Writes the bag to ``-o`` (an existing one only with ``--force``), flushing its open chunk every
``--flush-period`` seconds, so a killed recorder loses at most that much. Prints a status line
on stderr and the recorder's log (the count recorded at the end). Ctrl-C (or SIGTERM) drains
what is still arriving, closes the bag and exits 0: stopping is the normal end; 2 for a bad
output path or parameter.
"""
from __future__ import annotations

import argparse

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import UsageError
from lightplace_ros.cli.console import status


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="*", help="topics to record (default: all discovered)")
    parser.add_argument("-o", "--output", required=True, help="the .mcap file to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing bag")
    from lightplace_ros.core.node_rules import rule
    parser.add_argument("--flush-period", type=checks.ruled(rule("recorder", "flush_period")),
                        default=1.0,
                        help="write the open chunk out after this many seconds (crash safety)")
    parser.add_argument("--ros-args", nargs=argparse.REMAINDER, default=[], dest="ros_args",
                        help="extra ROS arguments for the recorder node")


def run(args: argparse.Namespace) -> int:
    checks.topic_names("topic", args.topics)
    output = checks.output_file("-o", args.output, checks.BAG_EXTENSIONS)
    if output.exists() and not args.force:
        raise UsageError(f"-o {str(output)!r} exists; --force overwrites it")
    from lightplace_ros.cli import check_ros_args
    from lightplace_ros.launcher import _param_text
    from lightplace_ros.nodes import recorder_node
    from lightplace_ros.nodes._spin import ParameterError
    # typed as the launcher hands values to its nodes: 1e-05 stays a number, a path a string
    values = {"output": str(output), "topics": list(args.topics) or [""],
              "flush_period": float(args.flush_period), **({"overwrite": True} if args.force else {})}
    ros_args = ["--ros-args"]
    for name, value in values.items():
        ros_args += ["-p", f"{name}:={_param_text(value)}"]
    ros_args += args.ros_args[1:] if args.ros_args[:1] == ["--ros-args"] else args.ros_args
    check_ros_args(ros_args)
    status(args, f"recording {' '.join(args.topics) or 'all topics'} to {output}; Ctrl-C to stop")
    try:
        return recorder_node.main(["lightplace_record", *ros_args], in_command=True)
    except ParameterError as exc:
        raise UsageError(f"parameter error: {exc}") from None

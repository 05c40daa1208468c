"""``lightplace operator``: the operator placement prompt, in this terminal (see
lightplace_ros/operator_prompt.py). Start it in its own terminal on the robot laptop:

    lightplace operator --params-file params/field.yaml
"""
from __future__ import annotations

import argparse

HELP = "the operator placement prompt that serves light configurations (field)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params-file", help="ROS parameters file (e.g. params/field.yaml)")
    parser.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="one parameter, e.g. -p response_timeout:=300.0 (repeatable)")
    parser.add_argument("--name", default="operator", help="node name (default: operator)")
    parser.add_argument("ros_args", nargs=argparse.REMAINDER,
                        help="anything after is passed to ROS as is (e.g. --ros-args -r ...)")


def run(args) -> int:
    from lightplace_ros.operator_prompt import main
    ros = ["--ros-args", "-r", f"__node:={args.name}"]
    if args.params_file:
        ros += ["--params-file", args.params_file]
    for p in args.param:
        ros += ["-p", p]
    extra = list(args.ros_args)
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    return main(["lightplace-operator", *ros, *extra])

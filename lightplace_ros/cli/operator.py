"""``lightplace operator``: the operator placement prompt, in this terminal (see
lightplace_ros/operator_prompt.py). Start it in its own terminal on the robot laptop:

    lightplace operator --params-file params/field.yaml
"""
from __future__ import annotations

import argparse
import re

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import UsageError

_NODE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_PARAMETER = re.compile(r"^[A-Za-z][A-Za-z0-9_.]*:=.*$")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params-file", help="ROS parameters file (e.g. params/field.yaml)")
    parser.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="one parameter, e.g. -p response_timeout:=300.0 (repeatable)")
    parser.add_argument("--name", default="operator", help="node name")
    parser.add_argument("ros_args", nargs=argparse.REMAINDER,
                        help="anything after is passed to ROS as is (e.g. --ros-args -r ...)")


def run(args) -> int:
    if not _NODE_NAME.match(args.name):
        raise UsageError(f"--name {args.name!r}: a node name is a letter, then letters, digits and '_'")
    ros = ["--ros-args", "-r", f"__node:={args.name}"]
    if args.params_file:
        ros += ["--params-file", str(checks.yaml_mapping_file("--params-file", args.params_file))]
    for p in args.param:
        if not _PARAMETER.match(p):
            raise UsageError(f"-p {p!r}: expected NAME:=VALUE, e.g. -p response_timeout:=300.0")
        ros += ["-p", p]
    from lightplace_ros.operator_prompt import main
    extra = list(args.ros_args)
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    return main(["lightplace-operator", *ros, *extra])

"""``lightplace operator``: the operator placement prompt, in this terminal (see
lightplace_ros/operator_prompt.py), or with ``--web`` as a page for a phone
(lightplace_ros/operator_web/server.py). Start it in its own terminal on any machine of the
field graph's ROS domain (the robot laptop; the workstation of a robot + workstation split), with
the run's params file, as ``lightplace field`` prints it:

    lightplace operator --domain-id 0 --params-file <run folder>/params.yaml
    lightplace operator --web --bind 0.0.0.0 --params-file <run folder>/params.yaml

Stopped by Ctrl-C (SIGTERM) it exits 130 (143), as every command does, once the open request
was ended (aborted with ``ask_again``: the placer asks again when an operator is back).

Runs until stopped, serving the ``apply_configuration`` action: it prints each request (which
lights to place where) and reads the operator's answer, or with ``--web`` prints the page's URL
(with its token and a QR code when served beyond this machine). Writes no file. Exits 1 when
another operator already serves the graph, the page's address cannot be served, or (without
``--web``) its input is closed while no request is open (end of file: nobody could answer the
next one); 2 for a bad flag or parameter (``-p`` and ``--ros-args`` are checked by rcl's own
parser before ROS starts). Every error is one line ``lightplace operator: ...``.
"""
from __future__ import annotations

import argparse
import re
import signal

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import (EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_USAGE,
                                         CommandFailed, UsageError)

_NODE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_PARAMETER = re.compile(r"^[A-Za-z][A-Za-z0-9_.]*:=.*$")
EXIT_STOPPED = {signal.SIGINT: EXIT_INTERRUPTED, signal.SIGTERM: EXIT_TERMINATED}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params-file", help="ROS parameters file (e.g. params/field.yaml)")
    parser.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="one parameter, e.g. -p response_timeout:=300.0 (repeatable)")
    parser.add_argument("--name", default="operator", help="node name")
    parser.add_argument("--domain-id", type=checks.domain_id, default=None,
                        help="ROS_DOMAIN_ID of the field graph it serves (default: "
                             "$ROS_DOMAIN_ID when set, else 0, the domain `lightplace field` "
                             "uses then)")
    parser.add_argument("--web", action="store_true",
                        help="serve the operator page instead of prompting in this terminal")
    parser.add_argument("--bind", default=None, metavar="HOST",
                        help="with --web: the address to serve on (default 127.0.0.1, this "
                             "machine only; any other needs the printed token)")
    parser.add_argument("--port", type=checks.tcp_port, default=None, metavar="N",
                        help="with --web: the TCP port (default 8642; 0: any free one)")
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
    if not args.web and (args.bind is not None or args.port is not None):
        raise UsageError("--bind and --port serve the operator page: add --web")
    if args.port is not None and not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    if args.domain_id is not None:
        import os
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    from lightplace_ros import operator_prompt
    from lightplace_ros.cli import check_ros_args
    from lightplace_ros.nodes import _spin
    from lightplace_ros.nodes._spin import NodeFinished, ParameterError
    extra = list(args.ros_args)
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    check_ros_args([*ros, *extra])   # a -p rcl cannot parse: one line, as for --ros-args
    argv = ["lightplace-operator", *ros, *extra]
    _spin.IN_COMMAND = True
    try:
        if args.web:
            from lightplace_ros.operator_web import server
            code = server.main(argv, args.bind or server.DEFAULT_BIND,
                               server.DEFAULT_PORT if args.port is None else args.port)
        else:
            code = operator_prompt.main(argv)
    except ParameterError as exc:
        raise UsageError(f"parameter error: {exc}") from None
    except NodeFinished as finished:
        if finished.code == EXIT_USAGE:
            raise UsageError(finished.message) from None
        raise CommandFailed(finished.message) from None
    finally:
        _spin.IN_COMMAND = False
    if code == 0 and operator_prompt.STOP_SIGNALS:
        return EXIT_STOPPED[operator_prompt.STOP_SIGNALS[0]]
    return code

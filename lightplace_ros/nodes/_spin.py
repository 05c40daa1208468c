"""The one way every lightplace node process runs: init, spin robustly, shut down.

``rclpy.spin()`` was seen to miss SIGINT/SIGTERM now and then on these wheels; a loop of
``spin_once`` while ``rclpy.ok()`` does not. Nodes end their process by raising
:class:`NodeFinished` from a callback, and reject bad parameters by raising
:class:`ParameterError` (exit code 2 and one clear line on stderr, no traceback).
"""
from __future__ import annotations

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException, Executor, SingleThreadedExecutor
from rclpy.node import Node

EXIT_PARAMETER_ERROR = 2
SPIN_PERIOD_S = 0.1


class ParameterError(ValueError):
    """A node parameter is missing or has a value the node cannot use. The message should
    name the parameter and say what is allowed, e.g. ``rate_hz must be > 0, got -1``."""


class NodeFinished(Exception):
    """Raised from a callback when the node's work is done; ends the process with ``code``."""

    def __init__(self, code: int = 0):
        super().__init__(code)
        self.code = code


def run_node(node_factory: Callable[[], Node], args: Sequence[str] | None = None,
             executor_factory: Callable[[], Executor] = SingleThreadedExecutor) -> int:
    """Run one node in this process and return the process exit code: 0 on a normal stop
    (SIGINT, SIGTERM, external shutdown, NodeFinished(0)), NodeFinished's code, or 2 with a
    one-line message for a ParameterError (raised while constructing or in a callback).
    Other exceptions propagate after the node and context are cleaned up."""
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    executor = executor_factory()
    try:
        node = node_factory()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        return 0
    except NodeFinished as finished:
        return finished.code
    except ParameterError as exc:
        name = node.get_name() if node is not None else _node_name(args)
        print(f"{name}: parameter error: {exc}", file=sys.stderr, flush=True)
        return EXIT_PARAMETER_ERROR
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _node_name(args: Sequence[str] | None) -> str:
    """The ``__node:=`` remap from the command line, else the program name (for messages
    about failures that happen before the node exists)."""
    argv = list(args) if args is not None else sys.argv
    for arg in argv:
        if arg.startswith("__node:="):
            return arg.split(":=", 1)[1]
    return argv[0] if argv else "node"


def declare(node: Node, name: str, default, check: Callable[[object], bool] | None = None,
            allowed: str = ""):
    """Declare parameter ``name`` and return its value; raise ParameterError saying what is
    ``allowed`` when ``check(value)`` is false."""
    try:
        value = node.declare_parameter(name, default).value
    except InvalidParameterTypeException as exc:
        raise ParameterError(f"{name} must be of type {type(default).__name__}: "
                             f"{exc}") from None
    if check is not None and not check(value):
        raise ParameterError(f"{name} must be {allowed}, got {value!r}")
    return value

"""The one way every lightplace node process runs: init, spin robustly, shut down.

``rclpy.spin()`` was seen to miss SIGINT/SIGTERM now and then on these wheels; a loop of
``spin_once`` while ``rclpy.ok()`` does not. Nodes end their process by raising
:class:`NodeFinished` from a callback, and reject bad parameters by raising
:class:`ParameterError` (exit code 2 and one clear line on stderr, no traceback).

Parameters: ``-p name:=value`` on the command line wins over ``--params-file`` for every node.
rcl alone would let a params file's entry for the node (``operator: ros__parameters: ...``)
beat ``-p`` (which rcl files under ``/**``), so a documented ``--params-file field.yaml -p
response_timeout:=5.0`` silently kept the file's value. ``run_node`` hands the ``-p`` values
to the node as rclpy parameter overrides, which rank above both.

With ``LIGHTPLACE_CPUS`` in its environment (``ros_env.CPUS_ENV``; the graph launcher sets it
on a 2-CPU machine, ``graph.cpu_layout``) the process pins itself to those CPUs before rclpy
starts; a value it cannot use ends it with exit code 2 and one line, as a bad parameter does.

SIGINT and SIGTERM are handled here, not by rclpy, so that the node can still talk when asked
to stop: a node's optional ``on_shutdown()`` runs first (stop the motors, cancel an open action
goal) and the futures it returns get up to ``SHUTDOWN_GRACE_S`` of spinning to complete.
"""
from __future__ import annotations

import gc
import os
import signal
import sys
import time
from typing import Callable, Sequence

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException, Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from lightplace_ros import ros_env

EXIT_PARAMETER_ERROR = 2
SPIN_PERIOD_S = 0.1
#: a node asked to stop waits this long for what its on_shutdown set off (cancelling a goal
#: whose acceptance is still on its way): with 1 s, on a loaded 2-core CI machine, a survey
#: node stopped right after sending its goal exited before the acceptance came, and the goal
#: was never cancelled; the launchers escalate to SIGTERM only after 5 s
SHUTDOWN_GRACE_S = 3.0
SHUTDOWN_SETTLE_TURNS = 10
#: set by a ``lightplace`` command that runs a node in its own process (``operator``): the
#: node's parameter errors and ending messages go to the command's error boundary, one line
#: ``lightplace <command>: ...`` like every other error of the command
IN_COMMAND = False


class ParameterError(ValueError):
    """A node parameter is missing or has a value the node cannot use. The message should
    name the parameter and say what is allowed, e.g. ``rate_hz must be > 0, got -1``."""


class NodeFinished(Exception):
    """Raised from a callback when the node's work is done; ends the process with ``code``,
    after printing ``message`` (why, one line) on stderr under the node's name (``run_node``;
    with ``in_command`` the caller prints it)."""

    def __init__(self, code: int = 0, message: str = ""):
        super().__init__(code)
        self.code = code
        self.message = message


def events_executor() -> Executor:
    """rclpy's events executor (``rclpy.experimental``, C++): it queues each event as it comes
    instead of rebuilding and scanning a wait set in Python on every turn, which cost the mission
    nodes about a millisecond per message hop (issue 19). The mission nodes on a step's critical
    path run on it, and so do the field nodes that stream (recorder, serial_lux, field_survey:
    half a rehearsal's CPU went into wait sets). Not the stand-ins, whose timers pace the
    simulated robot: on it, a simulated_lux restarted mid-rehearsal wrote two lines and then none
    for 10 min, and the kobuki stand-in's 0.25 s checkpoint fell 0.117 m behind its pose once
    (test_bridge_routes' bound: 0.1 m); causes not found, on the default executor neither did.
    Caveats (rclpy 7.1): an exception escaping a Future's done-callback ends the process with
    SIGSEGV under it (an exception from a subscription or timer callback reaches ``run_node`` as
    usual), so such callbacks go through ``nodes/_goals.py``'s guard; a callback taking the
    message info raises ``SystemError`` (the recorder's bag times are its own); and a coroutine
    awaiting a Future is polled in a busy loop, so the nodes whose action servers await one
    (turtlebot_bridge, the scripted operator) stay on the default executor."""
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def pin_process(cpus: set[int]) -> None:
    """Run every thread of this process on ``cpus``, the ones imports started (OpenBLAS's
    pool) as well as this one; threads started later inherit it."""
    for task in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(task), cpus)
        except ProcessLookupError:
            pass   # a thread that ended meanwhile


def run_node(node_factory: Callable[..., Node], args: Sequence[str] | None = None,
             executor_factory: Callable[[], Executor] = SingleThreadedExecutor,
             in_command: bool | None = None) -> int:
    """Run one node in this process and return the process exit code: 0 on a normal stop
    (SIGINT, SIGTERM, external shutdown, NodeFinished(0)), NodeFinished's code, or 2 with a
    one-line message for a ParameterError (raised while constructing or in a callback; with
    ``in_command``, a ``lightplace`` command running the node, it is raised instead, after the
    clean-up, for the command's error boundary to print under the command's name; None: as
    :data:`IN_COMMAND` says). A NodeFinished with a message is raised likewise.
    Other exceptions propagate after the node and context are cleaned up.
    ``node_factory`` takes rclpy Node keyword options (``parameter_overrides``)."""
    in_command = IN_COMMAND if in_command is None else in_command
    argv = list(args) if args is not None else list(sys.argv)
    try:   # before rclpy and DDS start their threads: they inherit it
        cpus = ros_env.cpus_from_env()
    except ValueError as exc:
        print(f"{_node_name(args)}: {exc}", file=sys.stderr, flush=True)
        return EXIT_PARAMETER_ERROR
    if cpus is not None:
        pin_process(cpus)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop_requested: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: stop_requested.append(number))
    node = None
    executor = executor_factory()
    try:
        node = node_factory(parameter_overrides=command_line_parameters(argv))
        warn_undeclared(node, argv)
        executor.add_node(node)
        # the world, basis and imports built so far live as long as the node: out of the
        # collector's reach, a collection during a step scans only what the steps create
        gc.freeze()
        while rclpy.ok() and not stop_requested:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        if stop_requested and rclpy.ok():
            _finish(executor, node)
        # a node whose work has a result says whether it was stopped before writing it
        return getattr(node, "stopped_exit_code", 0) if stop_requested else 0
    except NodeFinished as finished:
        if finished.message and in_command:
            raise
        if finished.message:
            name = node.get_name() if node is not None else _node_name(args)
            print(f"{name}: {finished.message}", file=sys.stderr, flush=True)
        return finished.code
    except ParameterError as exc:
        if in_command:
            raise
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


def command_line_parameters(argv: Sequence[str]) -> list[Parameter]:
    """The ``-p name:=value`` / ``--param name:=value`` of the ROS arguments, later ones winning,
    values read as YAML like rcl does. ``-p node:name:=value`` (for one node) is left to rcl."""
    values: dict[str, object] = {}
    in_ros_args = False
    words = iter(argv)
    for word in words:
        if word == "--ros-args":
            in_ros_args = True
        elif word == "--":
            in_ros_args = False
        elif in_ros_args and word in ("-p", "--param"):
            name, sep, text = next(words, "").partition(":=")
            if sep and ":" not in name:
                values[name] = yaml.safe_load(text)
    return [Parameter(name, value=value) for name, value in values.items()]


def requested_parameters(argv: Sequence[str], node_name: str) -> set[str]:
    """The parameter names the command line asks this node for: ``-p name:=value`` and the
    entries of a ``--params-file`` section for this node by name. The ``/**`` section is
    left out: it holds parameters for every node of a graph (the mission's), not all of
    which each node declares."""
    from lightplace_ros.core.params import read_yaml
    names = {p.name for p in command_line_parameters(argv)}
    words = list(argv)
    for flag, path in zip(words, words[1:]):
        if flag != "--params-file":
            continue
        try:
            data = read_yaml(path)
        except ValueError:
            continue   # rcl reports a file it cannot read
        for section, body in (data.items() if isinstance(data, dict) else ()):
            if str(section).strip("/") == node_name and isinstance(body, dict):
                names |= set(body.get("ros__parameters") or {})
    return names


def warn_undeclared(node: Node, argv: Sequence[str]) -> None:
    """Warn once about parameters given for this node that it does not declare (a misspelt
    ``-p respone_timeout:=5.0`` would otherwise be ignored without a word)."""
    unknown = sorted(name for name in requested_parameters(argv, node.get_name())
                     if not node.has_parameter(name))
    if unknown:
        node.get_logger().warning(f"ignoring parameter(s) this node does not have: "
                                  f"{', '.join(unknown)} (misspelt?)")


def _finish(executor: Executor, node: Node) -> None:
    """Let a node asked to stop act while ROS still works (see module doc). Once the futures it
    returned are done, a few more turns of the executor send what they set off (e.g. the result
    of an action goal the node ended: rclpy sends it from a task scheduled for a later turn). A
    node that returns none gets no more turns: its last act (a zero Twist) stays the last."""
    pending = list(getattr(node, "on_shutdown", lambda: [])() or [])
    settle = SHUTDOWN_SETTLE_TURNS if pending else 0
    deadline = time.monotonic() + SHUTDOWN_GRACE_S
    while pending and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        pending = [f for f in pending if not f.done()]
    for _ in range(settle):
        executor.spin_once(timeout_sec=0.01)


def _node_name(args: Sequence[str] | None) -> str:
    """The ``__node:=`` remap from the command line, else the program name (for messages
    about failures that happen before the node exists)."""
    argv = list(args) if args is not None else sys.argv
    for arg in argv:
        if arg.startswith("__node:="):
            return arg.split(":=", 1)[1]
    return argv[0] if argv else "node"


def declare(node: Node, name: str, default, check: Callable[[object], bool] | None = None,
            allowed: str = "", *, description: str, rule=None):
    """Declare parameter ``name`` with a descriptor (``description``: what it is for, its units
    and what its values mean; ``allowed`` as its ``additional_constraints``) and return its
    value; raise ParameterError saying what is ``allowed`` when ``check(value)`` is false.
    ``rule`` (a ``core.node_rules.Rule``, the definition the CLI's pre-start checks read too)
    gives both ``check`` and ``allowed``."""
    if rule is not None:
        check, allowed = rule.accepts, rule.allowed
    descriptor = ParameterDescriptor(description=description, additional_constraints=allowed)
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException as exc:
        raise ParameterError(f"{name} must be of type {type(default).__name__}: "
                             f"{exc}") from None
    if check is not None and not check(value):
        raise ParameterError(f"{name} must be {allowed}, got {value!r}")
    return value

"""The run rules of ``lightplace launch``, for the ``launch/*.launch.py`` files of ``ros2 launch``.

Imported only by those files (it needs the ``launch`` package of a full ROS install, which PyPI
does not carry). What plain ``ros2 launch`` does differently, and what these handlers change:
- its exit status is 0 unless launch itself fails, even when a node crashed: here a node that
  exits while the graph runs (or a ``finisher`` that exits non-zero) ends the launch with exit
  status 1 and an error line naming the node and its exit code; the ``finisher`` exiting 0
  (the mission monitor) ends it with 0;
- on a SIGINT to the launch process alone (``kill -INT``, a supervisor, a script) it assumes
  the nodes got the signal too and waits 5 s before escalating to SIGTERM, logged as errors:
  here the SIGINT is forwarded to every node, which stops within a second or two (a node
  that got it from the terminal as well just sees it twice).
Also the ``part`` launch argument of a robot + workstation split: ``all`` (default), ``robot``
or ``workstation`` starts every node, the robot's, or the others.
"""
from __future__ import annotations

import signal
from pathlib import Path

from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.events import Shutdown
from launch.events.process import SignalProcess
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution


PART_ARGUMENT = DeclareLaunchArgument(
    "part", default_value="all", choices=["all", "robot", "workstation"],
    description="which nodes to start: all, the robot's, or the workstation's")


def on_part(robot: bool) -> IfCondition:
    """The condition for a node of the robot (``robot``) or of the workstation."""
    return IfCondition(NotEqualsSubstitution(LaunchConfiguration("part"),
                                             "workstation" if robot else "robot"))


class NodeExited(RuntimeError):
    """A node of the graph exited while the graph was running: the launch fails with it."""


def run_rules(nodes, finisher=None, result_file=None) -> list:
    """Event handlers to append to a LaunchDescription holding ``nodes`` (launch_ros Node
    actions); ``finisher``, one of them or None, is the node whose exit 0 ends the run.
    ``result_file`` (a path or substitution, e.g. ``LaunchConfiguration("result_file")``):
    the finisher's exit 0 counts as the run's end only once that file exists; without it a
    finisher stopped by a signal before its work was done (exit 0) would end the launch as
    a success."""
    rules = [RegisterEventHandler(OnShutdown(on_shutdown=_forward_sigint))]
    for node in nodes:
        rules.append(RegisterEventHandler(OnProcessExit(
            target_action=node, on_exit=lambda event, context, node=node: _on_exit(
                event, context, node is finisher, result_file if node is finisher else None))))
    return rules


def _forward_sigint(event, _context):
    if event.due_to_sigint:
        return [EmitEvent(event=SignalProcess(signal_number=signal.SIGINT,
                                              process_matcher=lambda _process: True))]
    return None


def _on_exit(event, context, finishes: bool, result_file=None):
    if context.is_shutdown:
        return None      # stopped by the shutdown: a requested stop is no failure
    missing = result_file is not None and not Path(_resolved(context, result_file)).is_file()
    if finishes and event.returncode == 0 and not missing:
        return [EmitEvent(event=Shutdown(reason=f"{event.process_name} finished"))]

    def fail(_context):
        why = (f"without writing {_resolved(context, result_file)}" if event.returncode == 0
               else f"with code {event.returncode}")
        raise NodeExited(f"node '{event.process_name}' exited {why} while the graph was running")
    return [OpaqueFunction(function=fail)]


def _resolved(context, value) -> str:
    """A path given as text or as a launch substitution, as text."""
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions
    return perform_substitutions(context, normalize_to_list_of_substitutions(value))

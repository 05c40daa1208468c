"""The run rules of ``lightplace launch``, for the ``launch/*.launch.py`` files of ``ros2 launch``.

Imported only by those files (it needs the ``launch`` package of a full ROS install, which PyPI
does not carry). What plain ``ros2 launch`` does differently, and what these handlers change:
- its exit status is 0 unless launch itself fails, even when a node crashed: here a node that
  exits while the graph runs (or a ``finisher`` that exits non-zero) ends the launch with exit
  status 1 and an error line naming the node and its exit code; the ``finisher`` exiting 0
  (the mission monitor) ends it with 0;
- nodes started with ``**RESPAWN`` (launch's own respawn: ``respawn_delay``,
  ``respawn_max_retries``) and passed to ``run_rules(..., respawned=True)``: a death of one
  (any exit but 0 and 2, the deliberate ones) is logged with the restart count and launch
  starts it again alone; exit 0 or 2, or a death after ``MAX_RESPAWNS`` restarts (in the
  whole run: launch has no time window), ends the launch with exit status 1; the nodes
  ``restart_with`` maps a dying node to (its goals' clients) are killed, so launch starts them
  again with it (counted as their own restarts: launch counts every exit);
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

from launch.actions import (DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction,
                            RegisterEventHandler)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.events import Shutdown, matches_action
from launch.events.process import SignalProcess
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution

from lightplace_ros.launcher import MAX_RESPAWNS, NOT_RESPAWNED, RESPAWN_DELAY_S, describe_exit

#: the Node arguments of a node the launch starts again when it dies (as the pip launcher's
#: ``NodeSpec(respawn=True)``)
RESPAWN = {"respawn": True, "respawn_delay": RESPAWN_DELAY_S, "respawn_max_retries": MAX_RESPAWNS}


PART_ARGUMENT = DeclareLaunchArgument(
    "part", default_value="all", choices=["all", "robot", "workstation"],
    description="which nodes to start: all, the robot's, or the workstation's")


def on_part(robot: bool) -> IfCondition:
    """The condition for a node of the robot (``robot``) or of the workstation."""
    return IfCondition(NotEqualsSubstitution(LaunchConfiguration("part"),
                                             "workstation" if robot else "robot"))


class NodeExited(RuntimeError):
    """A node of the graph exited while the graph was running: the launch fails with it."""


def run_rules(nodes, finisher=None, result_file=None, respawned: bool = False,
              restart_with=None) -> list:
    """Event handlers to append to a LaunchDescription holding ``nodes`` (launch_ros Node
    actions); ``finisher``, one of them or None, is the node whose exit 0 ends the run;
    ``respawned``: every node was made with ``**RESPAWN``; ``restart_with``: node -> the
    nodes to restart with it.
    ``result_file`` (a path or substitution, e.g. ``LaunchConfiguration("result_file")``):
    the finisher's exit 0 counts as the run's end only once that file exists; without it a
    finisher stopped by a signal before its work was done (exit 0) would end the launch as
    a success."""
    rules = [RegisterEventHandler(OnShutdown(on_shutdown=_forward_sigint))]
    for node in nodes:
        restarts = [] if respawned else None
        rules.append(RegisterEventHandler(OnProcessExit(
            target_action=node, on_exit=lambda event, context, node=node, restarts=restarts:
            _on_exit(event, context, node is finisher, result_file if node is finisher else None,
                     restarts, (restart_with or {}).get(node, ())))))
    return rules


def _forward_sigint(event, _context):
    if event.due_to_sigint:
        return [EmitEvent(event=SignalProcess(signal_number=signal.SIGINT,
                                              process_matcher=lambda _process: True))]
    return None


def _on_exit(event, context, finishes: bool, result_file=None, restarts: list | None = None,
             clients=()):
    """What a node's exit does; ``restarts`` (a respawned node's): one entry per restart so
    far, counted here as launch counts them; ``clients``: nodes to kill so they restart too."""
    if context.is_shutdown:
        return None      # stopped by the shutdown: a requested stop is no failure
    missing = result_file is not None and not Path(_resolved(context, result_file)).is_file()
    if finishes and event.returncode == 0 and not missing:
        return [EmitEvent(event=Shutdown(reason=f"{event.process_name} finished"))]
    code = event.returncode
    if restarts is not None and code not in NOT_RESPAWNED and len(restarts) < MAX_RESPAWNS:
        restarts.append(code)     # launch starts it again after respawn_delay
        return [LogInfo(msg=f"[launcher] '{event.process_name}' exited with "
                            f"{describe_exit(code)}; restarted ({len(restarts)} of "
                            f"{MAX_RESPAWNS})"),
                *(EmitEvent(event=SignalProcess(signal_number=signal.SIGKILL,
                                                process_matcher=matches_action(client)))
                  for client in clients)]
    again = f" (restarted {len(restarts)} times)" if restarts else ""

    def fail(_context):
        why = (f"without writing {_resolved(context, result_file)}" if code == 0
               else f"with code {code}")
        raise NodeExited(f"node '{event.process_name}' exited {why}{again} while the graph "
                         f"was running")
    return [OpaqueFunction(function=fail)]


def _resolved(context, value) -> str:
    """A path given as text or as a launch substitution, as text."""
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions
    return perform_substitutions(context, normalize_to_list_of_substitutions(value))

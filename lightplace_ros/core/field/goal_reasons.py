"""Why a GoToCell goal ended: the result's ``reason`` code, as plain Python (no ROS).

The numbers are the constants of ``msg_defs/action/GoToCell.action`` (``GoToCell.Result.BUMPER``
...; ``test/test_msgs.py`` checks the two agree). The servers (the Turtlebot bridge, the
simulator) set the code; the clients decide on it, never on the result's message, which is for
people: the survey whether a failed stop is worth a second try (:func:`worth_retrying`), the
planner whether to plan around the cell (:func:`cell_in_the_way`).
"""
from __future__ import annotations

from enum import IntEnum


class GoalReason(IntEnum):
    UNKNOWN = 0       # not said (a server from before the codes)
    REACHED = 1
    TIMEOUT = 2
    BLOCKED = 3       # no progress for the stall timeout: something in the way
    BUMPER = 4
    CLIFF = 5
    WHEEL_DROP = 6
    POSE_GAP = 7
    POSE_JUMP = 8
    REJECTED = 9      # refused for now (another goal runs, battery critical, ...)
    NO_ROUTE = 10
    NOT_FREE = 11     # the cell is not free, or is blocked
    CANCELED = 12


#: the cell itself cannot be reached, and trying again would end the same way: something in
#: the way or a safety stop on the way into it, the cell blocked or not free, no route to it
BLOCKING = frozenset({GoalReason.BLOCKED, GoalReason.BUMPER, GoalReason.CLIFF,
                      GoalReason.WHEEL_DROP, GoalReason.NOT_FREE, GoalReason.NO_ROUTE})
#: stops on the way into the cell: the cell is in the way (the planner may go around it)
IN_THE_WAY = frozenset({GoalReason.BLOCKED, GoalReason.BUMPER, GoalReason.CLIFF,
                        GoalReason.WHEEL_DROP})


def reason_of(code: int) -> GoalReason:
    """``code`` as a GoalReason (a number this module does not know: UNKNOWN)."""
    try:
        return GoalReason(int(code))
    except ValueError:
        return GoalReason.UNKNOWN


def worth_retrying(code: int) -> bool:
    """Whether a goal that failed with ``code`` may succeed later: the failure passes (a pose
    gap, a timeout, a jump, a rejected goal, a cancel) or was not said (UNKNOWN: one more try
    costs less than a cell left unmeasured)."""
    return reason_of(code) not in BLOCKING


def cell_in_the_way(code: int) -> bool:
    """Whether the robot was stopped on its way into the goal cell by the cell itself."""
    return reason_of(code) in IN_THE_WAY

"""An action server in a test's probe that stands between a mission node and the real server:
it passes goals on, fails the ones the test says, and holds others until released."""
from __future__ import annotations

from typing import Callable

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient, ActionServer
from rclpy.task import Future


def moved(action: str, prefix: str = "relay") -> dict[str, str]:
    """The remaps that move a node's side of ``action`` to ``prefix/action`` (rcl remaps an
    action by its topics and services)."""
    return {f"{action}/_action/{part}": f"{prefix}/{action}/_action/{part}"
            for part in ("send_goal", "cancel_goal", "get_result", "feedback", "status")}


class GoalRelay:
    """Serves ``action_type`` as ``relay/<name>`` and passes each goal on to ``name``, except:
    ``fail(goal)`` returning a result ends that goal aborted with it, and a goal for which
    ``hold(goal)`` is true waits for ``release`` first. ``received`` lists every goal."""

    def __init__(self, node, action_type, name: str,
                 fail: Callable[[object], object | None] = lambda goal: None,
                 hold: Callable[[object], bool] = lambda goal: False):
        self.received: list = []
        self.fail, self.hold = fail, hold
        self.held: list = []
        self.release = Future()
        self.client = ActionClient(node, action_type, name)
        self.server = ActionServer(node, action_type, f"relay/{name}", self._execute)

    async def _execute(self, goal_handle):
        goal = goal_handle.request
        self.received.append(goal)
        failed = self.fail(goal)
        if failed is not None:
            goal_handle.abort()
            return failed
        if self.hold(goal):
            self.held.append(goal)
            await self.release
        sent = await self.client.send_goal_async(goal)
        outcome = await sent.get_result_async()
        if outcome.status == GoalStatus.STATUS_SUCCEEDED:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return outcome.result

"""Action goals that are sent again until a server accepts one (planner and placer).

A goal request can get lost: sent in the moment discovery reports a server ready before the
server sees the client (the ``server_is_ready()`` race), or to a server that died and is being
restarted. rclpy then never completes the request's future. :class:`ResentGoal` sends a goal
once the server is ready and sends it again whenever no acceptance came within
``acceptance_timeout`` seconds. The first copy accepted is the goal; a copy accepted after it
is cancelled. The servers answer a repeated goal (the same step, the same configuration)
without acting twice, so a copy that did get through unseen does no harm.

Not covered here: a server that dies after accepting a goal; its result never comes (the mission
waits, as for any unanswered goal). The field graph covers it: the launcher restarts the
goal's clients with the server (``NodeSpec.restart_with``, ``field_graph.GOAL_CLIENTS``), and
each restarted client sends its goal again.
"""
from __future__ import annotations

import time
from typing import Callable

from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.task import Future

CHECK_PERIOD_S = 0.1
#: seconds an action server keeps a finished goal (rclpy's default: 900). Every status message
#: lists every goal kept, and each client turns the whole list into Python messages: with the
#: default, a 100-step mission's planner spent ~9 ms per status message on the last steps'
#: lists of ~100 goals, twice a step, on its critical path. The results are asked for when a
#: goal is accepted, long before it ends, and a repeated goal is answered from the servers'
#: own state (the pose history, the applied configuration), so nothing needs a finished goal.
RESULT_TIMEOUT_S = 1


class ResentGoal:
    """One goal of ``client``, sent (and resent) until accepted. ``on_result(outcome)`` gets
    the accepted goal's result response (``.status``, ``.result``); ``on_rejected()`` runs when
    the server refuses the goal. ``what`` names the goal in log lines."""

    def __init__(self, node: Node, client: ActionClient, goal, what: str,
                 on_result: Callable, on_rejected: Callable[[], None],
                 acceptance_timeout: float, feedback_callback: Callable | None = None):
        self._node, self._client, self._goal, self.what = node, client, goal, what
        self._on_result, self._on_rejected = on_result, on_rejected
        self._timeout = acceptance_timeout
        self._feedback_callback = feedback_callback
        self.handle = None          # the accepted goal's handle
        self.finished = False       # result received, or refused
        self._sent_at: float | None = None
        self._copies = 0
        self._sent: list = []       # the send requests' futures (acceptance responses)
        self._stopped = False       # cancel() was called
        self._timer = node.create_timer(CHECK_PERIOD_S, self._check)
        self._check()

    def _check(self) -> None:
        if self.handle is not None or self.finished:
            self._stop_timer()
            return
        waited = None if self._sent_at is None else time.monotonic() - self._sent_at
        if (waited is None or waited >= self._timeout) and self._client.server_is_ready():
            if self._copies:
                self._node.get_logger().warning(
                    f"{self.what}: not accepted within {self._timeout:g} s; sending it again")
            self._copies += 1
            self._sent_at = time.monotonic()
            future = self._client.send_goal_async(self._goal,
                                                  feedback_callback=self._feedback_callback)
            self._sent.append(future)
            future.add_done_callback(self._guarded(self._on_response))

    def _guarded(self, callback: Callable) -> Callable:
        """``callback`` for a Future's done-callbacks: an exception it raises (a NodeFinished,
        a bug) is raised again from a one-shot timer, so it reaches ``run_node`` under every
        executor (under the events executor one escaping a done-callback is a SIGSEGV)."""
        def run(future) -> None:
            try:
                callback(future)
            except BaseException as exc:  # noqa: B902 - re-raised, not swallowed
                def reraise(error: BaseException = exc) -> None:
                    timer.cancel()
                    raise error
                timer = self._node.create_timer(0.0, reraise)
        return run

    def _on_response(self, future) -> None:
        handle = future.result()
        if self._stopped:
            return   # cancel() takes care of a copy answered after it
        if self.handle is not None or self.finished:
            if handle.accepted:
                handle.cancel_goal_async()   # a late copy of a goal already under way
            return
        if not handle.accepted:
            self.finished = True
            self._on_rejected()
            return
        self.handle = handle
        self._stop_timer()
        handle.get_result_async().add_done_callback(self._guarded(self._on_done))

    def _on_done(self, future) -> None:
        self.finished = True
        self._on_result(future.result())

    def cancel(self) -> list:
        """Stop sending; cancel the goal if it is under way, and any copy still waiting for
        its acceptance once that comes (a node stopping right after sending must not leave a
        goal running). Returns the futures to await."""
        self._stop_timer()
        self._stopped = True
        if self.handle is not None and not self.finished:
            return [self.handle.cancel_goal_async()]
        self.finished = True
        waits = []
        for sent in self._sent:
            if not sent.done():
                settled = Future()
                sent.add_done_callback(lambda f, s=settled: self._cancel_late(f, s))
                waits.append(settled)
        return waits

    @staticmethod
    def _cancel_late(sent, settled: Future) -> None:
        """A copy answered after cancel(): cancel it if it was accepted, then ``settled``."""
        handle = sent.result()
        if handle is None or not handle.accepted:
            settled.set_result(None)
            return
        handle.cancel_goal_async().add_done_callback(lambda _: settled.set_result(None))

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None

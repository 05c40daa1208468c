"""A mission node's pause and its way out (planner and placer; ``lightplace resume`` calls it).

A node that cannot go on by itself (a failed or rejected goal, an operator's abort) pauses:
it logs why as an error, publishes the reason on ``~/paused`` (std_msgs/String, latched: ""
while running, else the reason; ``/planner/paused`` for a node named ``planner``) and on
``/diagnostics`` (ERROR, "paused: <reason>"), and keeps what would continue the mission. The
service ``~/resume`` (std_srvs/srv/Trigger) then continues it: success and a message saying
what the node did; when the node is not paused, success false and "not paused".
"""
from __future__ import annotations

from typing import Callable

from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from lightplace_ros.nodes.diagnostics import ERROR, OK, NodeDiagnostics
from lightplace_ros.nodes.qos import LATCHED


class Pause:
    """``node``'s pause state. ``pause(reason, retry)``: paused until ``~/resume`` is called,
    which runs ``retry()`` (it returns what it did, for the caller's answer)."""

    def __init__(self, node: Node, diagnostics: NodeDiagnostics):
        self._node, self._diagnostics = node, diagnostics
        self.reason = ""
        self._retry: Callable[[], str] | None = None
        self._publisher = node.create_publisher(String, "~/paused", LATCHED)
        self._service = node.create_service(Trigger, "~/resume", self._on_resume)
        self._name = node.resolve_service_name("~/resume")
        self._publisher.publish(String(data=""))

    def __call__(self, reason: str, retry: Callable[[], str]) -> None:
        self._node.get_logger().error(f"{reason} (call {self._name} to resume)")
        self.reason, self._retry = reason, retry
        self._publisher.publish(String(data=reason))
        self._diagnostics.set(ERROR, f"paused: {reason}")

    def _on_resume(self, _request, response):
        if self._retry is None:
            response.success, response.message = False, "not paused"
            return response
        retry, self._retry, self.reason = self._retry, None, ""
        self._publisher.publish(String(data=""))
        self._diagnostics.set(OK, "running")
        response.success, response.message = True, retry()
        self._node.get_logger().info(f"resumed: {response.message}")
        return response

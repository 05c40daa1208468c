"""Every node's status on ``/diagnostics``, once a second and at once when it changes.

One DiagnosticStatus named after the node: its level (OK / WARN / ERROR) and message, the step
and configuration id it is at, and how many inputs it dropped (in total and by reason). Viewers
(rqt_runtime_monitor, Foxglove's diagnostics panel) and ``ros2 topic echo /diagnostics`` then
show a live graph even when nothing goes wrong; event statuses a node adds (a silent sensor)
go out in the same array.
"""
from __future__ import annotations

from typing import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import LATCHED

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
PERIOD_S = 1.0


class NodeDiagnostics:
    """Publishes ``node``'s status every PERIOD_S seconds. ``progress()`` returns the step and
    configuration id the node is at (``{"step": t, "config_id": c}``); ``dropped`` is the
    node's own reason -> count mapping (read at each publish, so the node only counts)."""

    def __init__(self, node: Node, progress: Callable[[], Mapping[str, int]],
                 dropped: Mapping[str, int] | None = None, hardware_id: str = ""):
        self.node = node
        self.progress = progress
        self.dropped = {} if dropped is None else dropped
        self.hardware_id = hardware_id
        self.level, self.message = OK, "running"
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", LATCHED)
        node.create_timer(PERIOD_S, self.publish)
        # a first status as soon as the node spins, so a node whose part of a short mission
        # ends within the first period has still announced itself
        self._announce = node.create_timer(0.0, self._first_status)

    def _first_status(self) -> None:
        self._announce.cancel()
        self.node.destroy_timer(self._announce)
        self.publish()

    def set(self, level: bytes, message: str, *events: DiagnosticStatus) -> None:
        """Change the node's level and message and publish at once (with ``events``)."""
        self.level, self.message = level, message
        self.publish(*events)

    def publish(self, *events: DiagnosticStatus) -> None:
        """The node's status, followed by ``events`` (statuses of things that just happened)."""
        values = {**self.progress(), "dropped inputs": sum(self.dropped.values()),
                  **{f"dropped: {reason}": n for reason, n in self.dropped.items()}}
        status = conversions.status_to_msg(self.node.get_name(), self.level, self.message,
                                           values, self.hardware_id)
        self.publisher.publish(conversions.diagnostics_to_msg(
            [status, *events], self.node.get_clock().now().to_msg()))

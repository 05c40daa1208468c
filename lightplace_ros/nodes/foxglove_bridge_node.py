"""Foxglove bridge node: the graph's topics, live, in the Foxglove app, without a ROS install.

Serves every topic it discovers (``topics``: only those; /rosout, /parameter_events and hidden
topics never) over the Foxglove WebSocket protocol (``foxglove.websocket.v1``) with the Foxglove
SDK from PyPI, on ``host``:``port`` (127.0.0.1:8765 by default; 0: any free port, logged). Each
topic is a channel with its ROS 2 definition as schema (``ros2msg``, the text rosbag2 embeds,
``bag.schema.schema_text``) and its CDR bytes untouched as messages (``cdr``), so Foxglove's ROS
panels (3D, Map, Plot, Diagnostics) decode them as they decode a bag. A full ROS install can
run ``foxglove_bridge`` (ros-jazzy-foxglove-bridge) instead: the same protocol and topics.

A topic's ROS subscription is made when the first Foxglove client subscribes to its channel,
with the publishers' QoS (transient local when they all offer it), so a client connecting late
still gets the latched maps and the history topics (step reports); it is dropped with the last
client's unsubscription.
"""
from __future__ import annotations

import threading
import time

import foxglove
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from lightplace_ros.bag.schema import schema_text
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.recorder_node import EXCLUDED, message_class

DEFAULT_PORT = 8765
DISCOVERY_PERIOD_S = 0.2


def offered_qos(offered: list) -> QoSProfile:
    """A subscription that matches every publisher and keeps their history when they offer it."""
    durable = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    return QoSProfile(depth=max([100] + [q.depth for q in offered]),
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT)


class _Listener(foxglove.ServerListener):
    """Foxglove's subscriptions (called on the SDK's threads), queued for the ROS thread."""

    def __init__(self):
        self.lock = threading.Lock()
        self.changes: list[tuple[str, int]] = []    # (topic, +1 subscribe / -1 unsubscribe)

    def on_subscribe(self, _client, channel) -> None:
        with self.lock:
            self.changes.append((channel.topic, 1))

    def on_unsubscribe(self, _client, channel) -> None:
        with self.lock:
            self.changes.append((channel.topic, -1))

    def take(self) -> list[tuple[str, int]]:
        with self.lock:
            changes, self.changes = self.changes, []
        return changes


class FoxgloveBridgeNode(Node):
    def __init__(self, **node_options):
        super().__init__("foxglove_bridge", **node_options)
        host = declare(self, "host", "127.0.0.1", description="address the Foxglove "
                       "WebSocket server listens on (0.0.0.0: every interface)")
        port = declare(self, "port", DEFAULT_PORT, lambda v: 0 <= v <= 65535, "0..65535",
                       description="TCP port of the Foxglove WebSocket server; 0 = any free "
                       "port (logged)")
        self.wanted = ["/" + t.lstrip("/") for t in declare(
            self, "topics", [""], description="topics to serve; empty = every topic it "
            "discovers except /rosout, /parameter_events and hidden ones") if t]
        self.listener = _Listener()
        try:
            self.server = foxglove.start_server(name="lightplace", host=host, port=port,
                                                server_listener=self.listener)
        except Exception as exc:  # noqa: BLE001 - the SDK's bind error, as one line
            raise ParameterError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self.channels: dict[str, tuple[str, foxglove.Channel] | None] = {}
        self.forwarding: dict[str, object] = {}
        self.viewers: dict[str, int] = {}
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(0.05, self._apply_subscriptions)
        self.get_logger().info(f"Foxglove WebSocket on ws://{host}:{self.server.port} "
                               f"({self.wanted or 'all topics'})")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or len(types) != 1:
                continue
            if (self.wanted and topic not in self.wanted) or (
                    not self.wanted and (topic in EXCLUDED or "/_" in topic)):
                continue
            try:
                schema = schema_text(types[0])
            except (OSError, ValueError) as exc:
                self.get_logger().warning(f"not serving {topic}: {types[0]}: {exc}")
                self.channels[topic] = None
                continue
            self.channels[topic] = (types[0], foxglove.Channel(
                topic, message_encoding="cdr", schema=foxglove.Schema(
                    name=types[0], encoding="ros2msg", data=schema.encode())))

    def _apply_subscriptions(self) -> None:
        for topic, change in self.listener.take():
            self.viewers[topic] = max(0, self.viewers.get(topic, 0) + change)
            if self.viewers[topic] and topic not in self.forwarding:
                self._subscribe(topic)
            elif not self.viewers[topic] and topic in self.forwarding:
                self.destroy_subscription(self.forwarding.pop(topic))

    def _subscribe(self, topic: str) -> None:
        type_name, channel = self.channels[topic]
        offered = [p.qos_profile for p in self.get_publishers_info_by_topic(topic)]

        def forward(data: bytes, info: dict) -> None:
            channel.log(data, log_time=info.get("source_timestamp") or time.time_ns())

        self.forwarding[topic] = self.create_subscription(
            message_class(type_name), topic, forward, offered_qos(offered), raw=True)

    def on_shutdown(self) -> list:
        self.server.stop()
        return []


def main(args=None):
    return run_node(FoxgloveBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

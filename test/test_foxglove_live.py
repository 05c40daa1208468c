"""The graph live in Foxglove (issue 28, "Done means" 3): an independent client written here on
``websockets``, speaking ``foxglove.websocket.v1`` to the Foxglove bridge node of
``lightplace graph --foxglove PORT``, subscribes to ``/step_report`` and a map and decodes them with the schemas
the server advertised (the bag's CDR decoder): the values equal what the graph published."""
from __future__ import annotations

import contextlib
import json
import os
import struct
import subprocess
import sys
import threading

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("foxglove")

from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from lightplace_msgs.msg import StepReport  # noqa: E402

from lightplace_ros.bag.decode import Decoder  # noqa: E402
from lightplace_ros.nodes.qos import HISTORY  # noqa: E402
from lightplace_ros.ros_env import strip_wheels_bootstrap  # noqa: E402

from field_helpers import START_TIMEOUT, RosProbe  # noqa: E402

pytestmark = pytest.mark.timeout(500)
#: long enough for the client to subscribe before the graph ends (a few seconds; the checks
#: take the steps from the one it subscribed at)
STEPS = 12
WANTED = ("/step_report", "/belief/mean_map")
#: the protocol's name, and the one the Foxglove SDK (0.30) negotiates for it: the same
#: messages (serverInfo, advertise, subscribe, binary message data), renamed
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


class FoxgloveClient:
    """Reads the server in a thread: its advertised channels, and the messages of the channels
    of WANTED it subscribed to, as (topic, payload)."""

    def __init__(self, url: str):
        self.stack = contextlib.ExitStack()
        self.ws = self.stack.enter_context(connect(url, subprotocols=SUBPROTOCOLS, max_size=None))
        self.channels: dict[int, dict] = {}
        self.subscribed: dict[int, str] = {}     # subscription id -> topic
        self.messages: list[tuple[str, bytes]] = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                elif frame[0] == 0x01:     # message data: sub id, log time, payload
                    sub, _time = struct.unpack_from("<IQ", frame, 1)
                    with self.lock:
                        self.messages.append((self.subscribed[sub], bytes(frame[13:])))
        except Exception:  # noqa: BLE001 - the connection closed at the test's end
            return

    def _on_text(self, op: dict) -> None:
        if op["op"] != "advertise":
            return
        for channel in op["channels"]:
            self.channels[channel["id"]] = channel
            if channel["topic"] in WANTED:
                sub = len(self.subscribed) + 1
                self.subscribed[sub] = channel["topic"]
                self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": sub, "channelId": channel["id"]}]}))

    def decoded(self, topic: str) -> list:
        channel = next(c for c in self.channels.values() if c["topic"] == topic)
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
        decoder = Decoder({channel["schemaName"]: channel["schema"]})
        with self.lock:
            payloads = [data for t, data in self.messages if t == topic]
        return [decoder.decode(channel["schemaName"], data) for data in payloads]


def test_foxglove_client_decodes_the_graphs_topics(ros_isolation):
    """``lightplace graph --foxglove PORT``: the live view is a node of the graph."""
    import socket
    env = strip_wheels_bootstrap(dict(os.environ))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = RosProbe("foxglove_probe")
    reports: dict[int, StepReport] = {}
    maps: list[OccupancyGrid] = []
    p.node.create_subscription(StepReport, "step_report", lambda m: reports.update({m.step: m}),
                               HISTORY)
    p.node.create_subscription(OccupancyGrid, "belief/mean_map", maps.append, QoSProfile(
        depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    client = None
    graph = subprocess.Popen([sys.executable, "-m", "lightplace_ros.cli", "graph", "--steps",
                              str(STEPS), "--timeout", "300", "--foxglove", str(port),
                              "--domain-id", str(ros_isolation.domain_id), "--figure", ""],
                             env=env, text=True, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, cwd=ros_isolation.run_dir.parent)
    try:
        def connected() -> bool:
            nonlocal client
            try:
                client = FoxgloveClient(f"ws://127.0.0.1:{port}")
            except OSError:
                assert graph.poll() is None, graph.communicate()
                return False
            return True
        p.spin_until(connected, START_TIMEOUT, "the graph's Foxglove server")
        p.spin_until(lambda: graph.poll() is not None, 330.0, "the end of the graph's mission")
        out, err = graph.communicate(timeout=60)
        assert graph.returncode == 0, err
        p.spin_until(lambda: len(reports) == STEPS + 1 and maps, 30.0, "the probe's messages")
    finally:
        if graph.poll() is None:
            graph.terminate()
            graph.wait(timeout=20)
        if client is not None:
            client.stack.close()
        p.close()
    # the client sees each step from the one it subscribed at (on a loaded machine it may
    # connect after the first steps: the bridge forwards what comes after the subscription)
    decoded = {m.step: m for m in client.decoded("/step_report")}
    assert sorted(reports) == list(range(STEPS + 1))
    assert decoded and sorted(decoded) == list(range(min(decoded), STEPS + 1)), sorted(decoded)
    assert client.decoded("/belief/mean_map")
    for step, got in decoded.items():
        sent = reports[step]
        for field in sent.get_fields_and_field_types():
            if field == "header":
                assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (
                    sent.header.stamp.sec, sent.header.stamp.nanosec, sent.header.frame_id)
            else:
                assert getattr(got, field) == getattr(sent, field), (step, field)
    sent_maps = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in maps}
    for got in client.decoded("/belief/mean_map"):
        sent = sent_maps[(got.header.stamp.sec, got.header.stamp.nanosec)]
        assert list(got.data) == list(sent.data)
        assert (got.info.width, got.info.height, got.info.resolution) == (
            sent.info.width, sent.info.height, sent.info.resolution)

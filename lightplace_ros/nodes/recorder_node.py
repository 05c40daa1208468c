"""Recorder node: records topics of a live graph to a rosbag2-compatible MCAP bag.

Parameters: ``output`` (the .mcap path, required), ``topics`` (names; empty = every topic it
discovers, except /rosout, /parameter_events and hidden ones), ``chunk_size``,
``flush_period`` (see ``lightplace_ros.bag.writer`` for the flush policy) and
``mission_metadata`` (true: also declare the mission parameters and store them in the bag's
``lightplace_mission`` metadata record, which ``lightplace replay --rebuild-belief`` uses).

An existing ``output`` is never truncated (unless ``overwrite``, ``lightplace record --force``):
a recorder restarted on the same output (the field graph's respawn) writes the first free
name beside it, ``bag_3.mcap`` -> ``bag_3.1.mcap``, ``bag_3.2.mcap``, ... (:func:`free_output`)
and logs which, so the streams recorded before the restart (``odom``, raw readings,
``/diagnostics``) stay in the earlier file; one cut off by a SIGKILL reads up to its last
flushed chunk (``--allow-truncated``).

Both times of a message in the bag, log and publish, are when the recorder took it
(``nodes/_spin.py``'s ``events_executor``: why).

Subscriptions are raw (the CDR bytes go to the bag untouched) with the publishers' QoS:
transient local when every publisher offers it (so a late recorder still gets the history),
reliable unless a publisher is best effort. On SIGINT/SIGTERM it drains what is still
arriving, closes the bag (summary and footer) and exits 0.
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
import time
from dataclasses import asdict
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from lightplace_ros.bag.writer import CHUNK_SIZE, FLUSH_PERIOD_S, BagWriter
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import (ParameterError, command_line_parameters, declare,
                                        events_executor)

MISSION_METADATA = "lightplace_mission"
EXCLUDED = ("/rosout", "/parameter_events")
DISCOVERY_PERIOD_S = 0.1
_POLICY_NAMES = {
    "history": {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all"},
    "reliability": {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"},
    "durability": {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
                   DurabilityPolicy.VOLATILE: "volatile"},
}


def message_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def free_output(path: Path) -> Path:
    """``path``, created empty, or when it exists the first free ``<stem>.<k><suffix>`` beside
    it (k = 1, 2, ...). Created exclusively: no earlier bag is ever truncated."""
    candidate, k = path, 0
    while True:
        try:
            os.close(os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            return candidate
        except FileExistsError:
            k += 1
            candidate = path.with_name(f"{path.stem}.{k}{path.suffix}")


def profile_dict(qos) -> dict:
    """An offered QoS profile as ``lightplace_ros.bag.schema.qos_yaml`` takes it."""
    out = {key: table.get(getattr(qos, key), "system_default") for key, table in _POLICY_NAMES.items()}
    out["depth"] = qos.depth
    out["liveliness"] = "automatic" if int(qos.liveliness) in (0, 1) else "manual_by_topic"
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        out[f"{key}_ns"] = getattr(qos, key).nanoseconds
    return out


class RecorderNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_recorder", **node_options)
        output = declare(self, "output", "", description="the .mcap bag file to write; "
                         "required; when it exists, the first free <name>.1.mcap, <name>.2.mcap "
                         "... beside it (unless overwrite)")
        if not output:
            raise ParameterError("parameter 'output' must name the .mcap file to write")
        overwrite = declare(self, "overwrite", False, description="true: truncate an "
                            "existing output instead of writing beside it (lightplace record "
                            "--force)")
        self.wanted = [t if t.startswith("/") else "/" + t for t in declare(
            self, "topics", [""], description="topics to record; empty = every topic it "
            "discovers except /rosout, /parameter_events and hidden ones") if t]
        chunk_size = declare(self, "chunk_size", CHUNK_SIZE, rule=rule("recorder", "chunk_size"),
                             description="a chunk is written out when it holds this many bytes")
        flush_period = declare(self, "flush_period", FLUSH_PERIOD_S,
                               rule=rule("recorder", "flush_period"), description="a chunk is "
                               "written out when its oldest message is this old (s): a killed "
                               "recorder loses at most this much")
        if not overwrite:   # every parameter checked first: a refused one leaves no file
            written = free_output(Path(output))
            if written != Path(output):
                self.get_logger().warning(f"{output} exists (an earlier start's bag, kept): "
                                          f"writing {written}")
            output = str(written)
        self.writer = BagWriter(output, chunk_size=chunk_size, flush_period=flush_period)
        if declare(self, "mission_metadata", False, description="true: also declare the "
                   "mission parameters and store them in the bag (lightplace replay "
                   "--rebuild-belief reads them)"):
            from lightplace_ros.nodes.mission_parameters import declare_mission_parameters
            settings, _ = declare_mission_parameters(self)
            self.writer.add_metadata(MISSION_METADATA, asdict(settings))
        self.received = 0
        self.last_received = time.monotonic()
        self._recorded: dict = {}
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(0.25, self.writer.maybe_flush)
        self._discover()
        self.get_logger().info(f"recording {self.wanted or 'all topics'} to {output}")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or len(types) != 1:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if not self.wanted and (topic in EXCLUDED or "/_" in topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            self._subscribe(topic, types[0], [p.qos_profile for p in publishers])

    def _subscribe(self, topic: str, type_name: str, offered: list) -> None:
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f"cannot record {topic}: type {type_name} not installed")
            self._recorded[topic] = None
            return
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        qos = QoSProfile(depth=max([1000] + [q.depth for q in offered]),
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        self.writer.add_topic(topic, type_name, [profile_dict(q) for q in offered])

        def on_message(data: bytes) -> None:
            now = time.time_ns()
            self.writer.write(topic, data, now, now)
            self.received += 1
            self.last_received = time.monotonic()

        self._recorded[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)

    def close(self) -> None:
        self.writer.close()


def main(args=None, drain_s: float = 0.3, drain_max_s: float = 3.0,
         in_command: bool = False) -> int:
    """Spin until SIGINT/SIGTERM, then drain (until ``drain_s`` without a message, at most
    ``drain_max_s``), close the bag and return 0. A parameter or file problem is one line and
    exit 2, or with ``in_command`` (``lightplace record``) a ParameterError for the command's
    error boundary to print under its own name."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    try:
        node = RecorderNode(parameter_overrides=command_line_parameters(
            args if args is not None else sys.argv))
    except Exception as exc:  # noqa: BLE001 - a parameter or file problem, one line
        rclpy.try_shutdown()
        if in_command:
            raise ParameterError(str(exc)) from None
        print(f"recorder: {exc}", file=sys.stderr, flush=True)
        return 2
    # the events executor: rclpy's own executor rebuilds its wait set in Python on every turn,
    # about 1.7 ms of CPU per message recorded (a rehearsal's 260 messages/s took 0.4 of a core)
    executor = events_executor()
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        end = time.monotonic() + drain_max_s
        while time.monotonic() < end and time.monotonic() - node.last_received < drain_s:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.close()
        node.get_logger().info(f"recorded {node.writer.count} messages")
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""A rosbag2-compatible MCAP writer (what ``ros2 bag record -s mcap`` writes on Jazzy).

Chunk and flush policy (what survives a crash): messages go into a zstd-compressed chunk
that is closed and written out when it holds ``chunk_size`` bytes (default 768 KiB, rosbag2's
MCAP default) or when its oldest message is ``flush_period`` seconds old (default 1 s; checked
on every write and by :meth:`maybe_flush`, which the recorder calls from a timer). Each closed
chunk (with its message indices) is flushed to the OS. A recorder killed with SIGKILL thus
loses at most the last ``flush_period`` seconds (or the open chunk); everything before reads
back with :func:`lightplace_ros.bag.reader.read_messages` (``allow_truncated=True``).
:meth:`close` writes the summary, the footer and the closing magic (a complete bag).
"""
from __future__ import annotations

import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from lightplace_ros.bag import schema

PROFILE = "ros2"
CHUNK_SIZE = 768 * 1024
FLUSH_PERIOD_S = 1.0
LIBRARY = "lightplace_ros.bag (rosbag2-compatible)"


class BagWriter:
    """Write raw CDR messages to ``path``. ``add_topic`` first, then ``write``; ``close`` at the end."""

    def __init__(self, path: str | Path, chunk_size: int = CHUNK_SIZE,
                 flush_period: float = FLUSH_PERIOD_S, compression: str = "zstd"):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kind)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._flush_period = flush_period
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._sequence: dict[str, int] = {}
        self._oldest_unflushed: float | None = None
        self.count = 0
        self.closed = False

    def add_topic(self, topic: str, type_name: str, qos_profiles: list[dict]) -> None:
        """Register ``topic`` of ``type_name`` (pkg/msg/Type) offered with ``qos_profiles``."""
        if topic in self._channels:
            return
        type_name = schema.normalize(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg",
                data=schema.schema_text(type_name).encode("utf-8"))
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": schema.qos_yaml(qos_profiles),
                      "topic_type_hash": schema.type_hash(type_name)})
        self._types[topic] = type_name
        self._sequence[topic] = 0

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record (e.g. the mission settings), written and flushed at once."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._file.flush()

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """One serialized message: log time = when received, publish time = when sent."""
        self._sequence[topic] += 1
        self._writer.add_message(channel_id=self._channels[topic], log_time=int(log_time_ns),
                                 data=bytes(data), publish_time=int(publish_time_ns),
                                 sequence=self._sequence[topic])
        self.count += 1
        if self._oldest_unflushed is None:
            self._oldest_unflushed = time.monotonic()
        self.maybe_flush()

    def maybe_flush(self) -> None:
        """Close and write the open chunk if its oldest message is ``flush_period`` s old."""
        if (self._oldest_unflushed is not None
                and time.monotonic() - self._oldest_unflushed >= self._flush_period):
            self.flush()

    def flush(self) -> None:
        if not self.closed:
            self._writer.flush()
            self._oldest_unflushed = None

    def close(self) -> None:
        if not self.closed:
            self._writer.finish()
            self._file.close()
            self.closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

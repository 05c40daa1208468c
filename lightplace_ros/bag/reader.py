"""Read MCAP bags record by record (so a bag cut off by a crash reads up to its last chunk).

Errors become :class:`BagError` with one line saying what is wrong with which file: this module
and ``decode`` are the damage boundary of every bag command (not a regular file, not MCAP,
truncated, a checksum, a damaged record, a channel without a schema, a payload that does not
decode). A command that uses a bag's messages reads them with ``decode.read_decoded``, which
decodes every one before the command acts on the first.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader


class BagError(Exception):
    """A bag that cannot be read: missing, not MCAP, truncated or corrupt (one-line message)."""


@dataclass
class BagMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    index: int = 0        # its number among all the bag's messages, in file order (1, 2, ...)
    channel_id: int = 0

    def where(self) -> str:
        return f"message {self.index} (on {self.topic}, channel {self.channel_id})"


@dataclass
class BagContents:
    """Everything but the messages: channels (topic -> type, metadata), metadata records, and
    whether the bag ended properly (``complete``; False for a bag cut off by a crash)."""
    types: dict[str, str] = field(default_factory=dict)
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False


def read_messages(path: str | Path, topics=None, allow_truncated: bool = False,
                  contents: BagContents | None = None) -> Iterator[BagMessage]:
    """Yield the messages of ``path`` in file order (optionally only ``topics``); fill
    ``contents`` on the way. A bag without its end raises BagError unless ``allow_truncated``."""
    path = Path(path)
    contents = contents if contents is not None else BagContents()
    wanted = None if topics is None else {_absolute(t) for t in topics}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    from lightplace_ros.core.params import not_a_regular_file
    problem = not_a_regular_file(path)
    if problem:
        raise BagError(f"cannot open bag {path}: {problem}")
    try:
        stream = open(path, "rb")
    except OSError as exc:
        raise BagError(f"cannot open bag {path}: {exc.strerror}") from None
    count = index = 0
    with stream:
        try:
            for record in StreamReader(stream, validate_crcs=True, record_size_limit=2**30).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                    contents.schemas[record.name] = record.data.decode("utf-8", errors="replace")
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    schema = schemas.get(record.schema_id)
                    contents.types[record.topic] = schema.name if schema else ""
                    contents.channel_metadata[record.topic] = dict(record.metadata)
                elif isinstance(record, Message):
                    index += 1
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise BagError(f"bag {path} is corrupt: message on unknown channel "
                                       f"{record.channel_id}")
                    if wanted is None or channel.topic in wanted:
                        count += 1
                        yield BagMessage(channel.topic, contents.types[channel.topic],
                                         record.log_time, record.publish_time, record.data,
                                         index, channel.id)
                elif isinstance(record, Metadata):
                    contents.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, (DataEnd, Footer)):
                    contents.complete = True
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - any failure of a damaged file, as one line
            if _is_truncation(exc) and allow_truncated:
                return
            raise BagError(_describe(path, exc, count)) from None
    if not contents.complete and not allow_truncated:
        raise BagError(f"bag {path} is truncated after {count} messages (no end record); "
                       f"the recorder was probably killed")


def read_contents(path: str | Path, allow_truncated: bool = False) -> BagContents:
    contents = BagContents()
    for _ in read_messages(path, topics=(), allow_truncated=allow_truncated, contents=contents):
        pass
    return contents


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def _is_truncation(exc: Exception) -> bool:
    from mcap.exceptions import EndOfFile
    return isinstance(exc, (EndOfFile, EOFError, struct.error))


def _describe(path: Path, exc: Exception, count: int) -> str:
    from mcap.exceptions import EndOfFile, InvalidMagic
    if isinstance(exc, InvalidMagic):
        return f"{path} is not an MCAP bag (bad magic bytes)"
    if _is_truncation(exc) or isinstance(exc, EndOfFile):
        return (f"bag {path} is truncated after {count} messages (it ends inside a record); "
                f"the recorder was probably killed")
    if isinstance(exc, CRCValidationError):
        return f"bag {path} is corrupt after {count} messages: chunk checksum mismatch"
    return f"bag {path} is corrupt after {count} messages: {type(exc).__name__}: {exc}".splitlines()[0]
